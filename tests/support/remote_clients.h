#pragma once

// What tests of microvold's TCP doors share: a free loopback port, and token-file entries whose
// hashes come from coreutils' sha256sum (not from microvol's code).

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <string>

#include "tests/support/scratch.h"

namespace microvol::testing {

// A TCP port nobody listens on now (the kernel picks it).
inline int freePort() {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address);
    socklen_t length = sizeof address;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length);
    ::close(fd);
    return ntohs(address.sin_port);
}

// A CA (ca.pem) and a server certificate for 127.0.0.1 and localhost signed by it (server.pem,
// server.key) in `dir`, made by the openssl tool; clients use the address, as a minimal system
// may not resolve "localhost". The tool's exit status and output.
inline CommandResult makeTestCertificates(const std::string& dir) {
    return runCommand(
        "cd " + dir +
        " && openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes "
        "-keyout ca.key -out ca.pem -days 2 -subj /CN=microvol-test-ca"
        " && openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes "
        "-keyout server.key -out server.csr -subj /CN=localhost"
        " && printf 'subjectAltName=DNS:localhost,IP:127.0.0.1' > san.cnf"
        " && openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial "
        "-out server.pem -days 2 -extfile san.cnf");
}

// One entry of a token file (daemon/config/token_file.h), indented for under "tokens:".
inline std::string tokenEntry(const std::string& name, const std::string& role,
                              const std::string& token) {
    const auto hash = runCommand("printf %s '" + token + "' | sha256sum | cut -d' ' -f1");
    return "  - name: " + name + "\n    role: " + role +
           "\n    sha256: " + hash.output.substr(0, 64) + "\n";
}

}  // namespace microvol::testing
