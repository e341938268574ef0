#pragma once

// Serves frames from any microvol Camera (typically a replay of real sections) as a GigE Vision
// camera: an in-process Aravis ArvGvFakeCamera whose fill pattern copies the source's frames.
// GigE Vision clients on the network (microvol's own aravis driver, Aravis' viewer, a
// GenICam-capable acquisition program) then receive real slices over the real protocol.
//
// The fake camera offers Mono8, Mono16 and RGB8 up to 2048x2048. Each frame the client's
// acquisition asks for takes the source's next frame; a source frame of another format is
// converted (Mono16 -> Mono8 keeps the high byte of its significant bits; gray <-> RGB by
// luma and replication), its top-left corner is copied, and the rest of a larger frame is 0.
// A source that fails (timeout, end of a replay) leaves the frame black and is counted.

#include <memory>
#include <string>

#include "drivers/camera.h"

namespace microvol::drivers {

class GigeReplayServer {
  public:
    // Starts serving on `interfaceAddress` (e.g. "127.0.0.1"); `source` must be Running. The
    // server owns the source from now on and grabs from it on Aravis' camera thread.
    // Errors: InvalidArgument (source not running), Unavailable (the address cannot be served,
    // e.g. another GigE camera already listens there).
    static Result<std::unique_ptr<GigeReplayServer>> start(std::unique_ptr<Camera> source,
                                                           const std::string& interfaceAddress,
                                                           const std::string& serial);
    ~GigeReplayServer();
    GigeReplayServer(const GigeReplayServer&) = delete;
    GigeReplayServer& operator=(const GigeReplayServer&) = delete;

    std::uint64_t framesServed() const;
    std::uint64_t sourceFailures() const;

    struct State;  // shared with the fill callback

  private:
    explicit GigeReplayServer(std::unique_ptr<State> state);
    std::unique_ptr<State> state_;
};

}  // namespace microvol::drivers
