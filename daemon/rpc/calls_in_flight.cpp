#include "daemon/rpc/calls_in_flight.h"

namespace microvol::daemon {

namespace {

// Lives exactly as long as its call: gRPC creates it when the call starts and destroys it with
// the call. It changes nothing in the call.
class CallCounter final : public grpc::experimental::Interceptor {
  public:
    explicit CallCounter(CallsInFlight& calls) : calls_(calls) { calls_.started(); }
    ~CallCounter() override { calls_.ended(); }
    CallCounter(const CallCounter&) = delete;
    CallCounter& operator=(const CallCounter&) = delete;

    void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
        methods->Proceed();
    }

  private:
    CallsInFlight& calls_;
};

class CallCounterFactory final : public grpc::experimental::ServerInterceptorFactoryInterface {
  public:
    explicit CallCounterFactory(CallsInFlight& calls) : calls_(calls) {}
    grpc::experimental::Interceptor* CreateServerInterceptor(
        grpc::experimental::ServerRpcInfo*) override {
        return new CallCounter(calls_);
    }

  private:
    CallsInFlight& calls_;
};

}  // namespace

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>
CallsInFlight::interceptorFactory() {
    return std::make_unique<CallCounterFactory>(*this);
}

void CallsInFlight::started() {
    std::lock_guard lock(mutex_);
    ++count_;
}

void CallsInFlight::ended() {
    std::lock_guard lock(mutex_);
    if (--count_ == 0) {
        none_.notify_all();
    }
}

bool CallsInFlight::waitUntilNone(std::chrono::steady_clock::time_point deadline) {
    std::unique_lock lock(mutex_);
    return none_.wait_until(lock, deadline, [&] { return count_ == 0; });
}

}  // namespace microvol::daemon
