// microvold: the capture-station daemon. Thin main: parse arguments, run the app.

#include "daemon/app/app.h"

int main(int argc, char** argv) {
    return microvol::daemon::runDaemon(argc, argv);
}
