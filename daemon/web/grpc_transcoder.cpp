#include "daemon/web/grpc_transcoder.h"

#include <chrono>

#include <google/protobuf/dynamic_message.h>
#include <google/protobuf/message.h>
#include <google/protobuf/util/json_util.h>
#include <grpcpp/completion_queue.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/support/byte_buffer.h>

#include <fmt/format.h>

namespace microvol::daemon {

namespace {

namespace pb = google::protobuf;

std::unique_ptr<pb::Message> newMessage(const pb::Descriptor& type) {
    // The generated classes: the descriptors come from the generated pool, linked in.
    return std::unique_ptr<pb::Message>(
        pb::MessageFactory::generated_factory()->GetPrototype(&type)->New());
}

grpc::ByteBuffer toBuffer(const std::string& bytes) {
    grpc::Slice slice(bytes);
    return grpc::ByteBuffer(&slice, 1);
}

bool fromBuffer(const grpc::ByteBuffer& buffer, pb::Message& message) {
    std::vector<grpc::Slice> slices;
    if (!buffer.Dump(&slices).ok()) {
        return false;
    }
    std::string bytes;
    bytes.reserve(buffer.Length());
    for (const auto& s : slices) {
        bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
    }
    return message.ParseFromString(bytes);
}

// One asynchronous step of the call, waited for on its own queue: the caller's thread does the
// call from start to end, as a synchronous client would.
bool await(grpc::CompletionQueue& queue) {
    void* tag = nullptr;
    bool ok = false;
    return queue.Next(&tag, &ok) && ok;
}

// The same for a read, which may wait as long as the stream is quiet: each second `idle` may
// cancel the call (the read then completes, unsuccessfully).
bool awaitRead(grpc::CompletionQueue& queue, grpc::ClientContext& context,
               const std::function<bool()>& idle, bool& cancelled) {
    for (;;) {
        void* tag = nullptr;
        bool ok = false;
        const auto next =
            queue.AsyncNext(&tag, &ok, std::chrono::system_clock::now() + std::chrono::seconds(1));
        if (next == grpc::CompletionQueue::GOT_EVENT) {
            return ok;
        }
        if (next == grpc::CompletionQueue::SHUTDOWN) {
            return false;
        }
        if (!cancelled && idle && !idle()) {
            context.TryCancel();
            cancelled = true;
        }
    }
}

}  // namespace

GrpcTranscoder::GrpcTranscoder(std::shared_ptr<grpc::Channel> channel, std::string_view service)
    : channel_(std::move(channel)),
      service_(pb::DescriptorPool::generated_pool()->FindServiceByName(std::string(service))) {}

const pb::MethodDescriptor* GrpcTranscoder::method(std::string_view name) const {
    return service_ == nullptr ? nullptr : service_->FindMethodByName(std::string(name));
}

grpc::Status GrpcTranscoder::call(const pb::MethodDescriptor& method, std::string_view requestJson,
                                  const Metadata& metadata,
                                  const std::function<bool(const std::string&)>& onMessage,
                                  const std::function<bool()>& idle) {
    auto request = newMessage(*method.input_type());
    if (!requestJson.empty()) {
        pb::util::JsonParseOptions parse;
        const auto parsed = pb::util::JsonStringToMessage(
            pb::StringPiece(requestJson.data(), requestJson.size()), request.get(), parse);
        if (!parsed.ok()) {
            return {grpc::StatusCode::INVALID_ARGUMENT,
                    fmt::format("{}: the request is not a valid {}: {}", method.name(),
                                method.input_type()->name(), parsed.message().as_string())};
        }
    }
    grpc::ClientContext context;
    for (const auto& [key, value] : metadata) {
        context.AddMetadata(key, value);
    }
    {
        std::lock_guard lock(mutex_);
        if (cancelled_) {
            return {grpc::StatusCode::UNAVAILABLE, "microvold is stopping"};
        }
        inFlight_.insert(&context);
    }
    grpc::CompletionQueue queue;
    grpc::GenericStub stub(channel_);
    const std::string path = fmt::format("/{}/{}", method.service()->full_name(), method.name());
    // Every method as a stream on the wire: one request written, then reads until the end (one
    // message for a unary method).
    auto stream = stub.PrepareCall(&context, path, &queue);
    std::string requestBytes;
    request->SerializeToString(&requestBytes);
    grpc::Status status;
    bool streaming = false;
    stream->StartCall(nullptr);
    if (await(queue)) {
        stream->Write(toBuffer(requestBytes), nullptr);
        if (await(queue)) {
            stream->WritesDone(nullptr);
            streaming = await(queue);
        }
    }
    pb::util::JsonPrintOptions print;
    print.preserve_proto_field_names = true;
    print.always_print_primitive_fields = true;
    bool stoppedByReader = false;
    while (streaming) {
        grpc::ByteBuffer buffer;
        stream->Read(&buffer, nullptr);
        if (!awaitRead(queue, context, idle, stoppedByReader)) {
            break;  // the end of the stream (or a failure: Finish says which)
        }
        auto response = newMessage(*method.output_type());
        std::string json;
        if (!fromBuffer(buffer, *response) ||
            !pb::util::MessageToJsonString(*response, &json, print).ok()) {
            context.TryCancel();
            status = {grpc::StatusCode::INTERNAL,
                      fmt::format("{}: a response could not be read", method.name())};
            stoppedByReader = true;
            break;
        }
        if (!onMessage(json)) {
            context.TryCancel();
            stoppedByReader = true;
            break;
        }
    }
    grpc::Status finished;
    stream->Finish(&finished, nullptr);
    await(queue);
    queue.Shutdown();
    void* tag = nullptr;
    bool ok = false;
    while (queue.Next(&tag, &ok)) {
    }
    {
        std::lock_guard lock(mutex_);
        inFlight_.erase(&context);
    }
    if (!status.ok()) {
        return status;
    }
    return stoppedByReader ? grpc::Status(grpc::StatusCode::CANCELLED, "cancelled by the reader")
                           : finished;
}

void GrpcTranscoder::cancel() {
    std::lock_guard lock(mutex_);
    cancelled_ = true;
    for (auto* context : inFlight_) {
        context->TryCancel();
    }
}

}  // namespace microvol::daemon
