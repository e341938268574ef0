#pragma once

// The real microvold with its browser interface on a free loopback port, an operator and a
// viewer token, and a replay session of the sample series with `slices` slices captured through
// the gateway with the operator token (so the operator, not the test, holds the capture lease).

#include <fstream>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <httplib.h>

#include "tests/support/daemon_process.h"
#include "tests/support/remote_clients.h"
#include "tests/support/scratch.h"

namespace microvol::testing {

class WebDaemon {
  public:
    static constexpr const char* kOperatorToken = "web-operator-3c9e1f";
    static constexpr const char* kViewerToken = "web-viewer-8b27d4";

    // Check ready() (and session() > 0) before use.
    explicit WebDaemon(int slices, const std::string& extraConfig = "")
        : dir_("microvol-web"), port_(freePort()) {
        std::ofstream(dir_.path() / "tokens.yaml")
            << "tokens:\n"
            << tokenEntry("bench", "operator", kOperatorToken)
            << tokenEntry("wall-screen", "viewer", kViewerToken);
        std::ofstream(dir_.path() / "microvold.yaml")
            << "web_listen: 127.0.0.1:" << port_ << "\ntoken_file: " << (dir_ / "tokens.yaml")
            << "\n"
            << extraConfig;
        daemon_ = std::make_unique<Daemon>(dir_.path() / "data", dir_.path() / "microvold.yaml");
        if (!daemon_->ready()) {
            return;
        }
        v1::CreateSessionRequest create;
        create.set_specimen("mouse brain");
        create.set_pixel_size_um(4);
        create.set_default_thickness_um(50);
        create.set_camera_uri("replay:" + std::string(MICROVOL_SAMPLE_SERIES));
        v1::Session session;
        if (!daemon_->stub().CreateSession(context().get(), create, &session).ok()) {
            return;
        }
        httplib::Client http("127.0.0.1", port_);
        http.set_read_timeout(60);
        const std::string capture = "{\"session_id\": " + std::to_string(session.id()) + "}";
        for (int k = 0; k < slices; ++k) {
            auto captured = http.Post("/api/v1/CaptureSlice",
                                      {{"Authorization", std::string("Bearer ") + kOperatorToken}},
                                      capture, "application/json");
            if (!captured || captured->status != 200) {
                return;
            }
        }
        if (volumeHolds(session.id(), static_cast<std::uint64_t>(slices))) {
            session_ = session.id();
        }
    }

    bool ready() const { return daemon_->ready() && session_ > 0; }
    Daemon& daemon() { return *daemon_; }
    int port() const { return port_; }
    std::string url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/"; }
    std::int64_t session() const { return session_; }
    const ScratchDir& dir() const { return dir_; }

  private:
    // Waits (on the event stream, at most 90 s) until the session's live volume holds `slices`
    // slices, so every test starts from one settled volume version.
    bool volumeHolds(std::int64_t session, std::uint64_t slices) {
        grpc::ClientContext c;
        c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(90));
        v1::WatchEventsRequest watch;
        watch.set_session_id(session);
        auto events = daemon_->stub().WatchEvents(&c, watch);
        v1::Event event;
        bool done = false;
        while (!done && events->Read(&event)) {
            if (event.kind() == "watching") {  // subscribed: now the state read cannot go stale
                v1::GetSessionRequest get;
                get.set_id(session);
                v1::Session state;
                done = daemon_->stub().GetSession(context().get(), get, &state).ok() &&
                       state.volume_slices() >= slices;
            } else {
                done = event.kind() == "volume" && event.count() >= slices;
            }
        }
        c.TryCancel();
        (void)events->Finish();
        return done;
    }

    ScratchDir dir_;
    int port_;
    std::unique_ptr<Daemon> daemon_;
    std::int64_t session_ = 0;
};

}  // namespace microvol::testing
