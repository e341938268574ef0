#pragma once

// JSON to the daemon's gRPC methods and back, through their protobuf descriptors (protobuf's
// JSON mapping, field names as in the .proto), so the browser interface calls the very service
// the gRPC clients call: one API, no second implementation of any method. Calls travel on an
// in-process channel to microvold's own server.

#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <google/protobuf/descriptor.h>
#include <grpcpp/channel.h>
#include <grpcpp/client_context.h>
#include <grpcpp/support/status.h>

namespace microvol::daemon {

using Metadata = std::vector<std::pair<std::string, std::string>>;

class GrpcTranscoder {
  public:
    // `channel` reaches the server of `service` (a full protobuf name).
    GrpcTranscoder(std::shared_ptr<grpc::Channel> channel, std::string_view service);

    // The method called `name` ("Render"); nullptr when the service has none.
    const google::protobuf::MethodDescriptor* method(std::string_view name) const;

    // Calls `method` with `requestJson` (an object; "" is the empty request) and gives each
    // response message, as JSON, to `onMessage` — once for a unary method, once per message
    // for a server stream; `onMessage` returning false cancels the call. While a stream is
    // quiet, `idle` (when given) is asked each second whether its reader is still there (false
    // cancels the call). A request that is not valid JSON for the method's request type is
    // INVALID_ARGUMENT naming the method; other statuses are the method's own. Thread-safe;
    // cancel() ends every call in flight.
    grpc::Status call(const google::protobuf::MethodDescriptor& method,
                      std::string_view requestJson, const Metadata& metadata,
                      const std::function<bool(const std::string&)>& onMessage,
                      const std::function<bool()>& idle = {});

    // Cancels the calls in flight and refuses new ones (UNAVAILABLE): the daemon is stopping.
    void cancel();

  private:
    std::shared_ptr<grpc::Channel> channel_;
    const google::protobuf::ServiceDescriptor* service_;
    std::mutex mutex_;
    bool cancelled_ = false;
    std::set<grpc::ClientContext*> inFlight_;
};

}  // namespace microvol::daemon
