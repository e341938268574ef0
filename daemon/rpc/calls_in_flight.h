#pragma once

// CallsInFlight: the server's calls counted from their start to their end (one interceptor per
// call, destroyed with it), so that a stop waits for calls and only for calls. gRPC's Shutdown
// deadline also waits for connections that carry no call — a client that merely stays connected
// held every stop to the full grace (2 s) — so microvold, once none is left, closes those
// connections at once (grpc_server_cancel_all_calls) instead of waiting them out.

#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>

#include <grpcpp/support/server_interceptor.h>

namespace microvol::daemon {

class CallsInFlight {
  public:
    // For ServerBuilder::experimental().SetInterceptorCreators; it refers to *this, which must
    // outlive the server.
    std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> interceptorFactory();
    // Blocks until no call is in flight or `deadline` passes; returns whether none is.
    bool waitUntilNone(std::chrono::steady_clock::time_point deadline);

    // For the interceptors: a call began; a call ended.
    void started();
    void ended();

  private:
    std::mutex mutex_;
    std::condition_variable none_;
    int count_ = 0;
};

}  // namespace microvol::daemon
