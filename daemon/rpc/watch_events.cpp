// WatchEvents: the event bus as a server stream. Events are queued by the bus' publishers (a
// capture or processing thread) and written one at a time by gRPC; a watcher that reads too
// slowly loses its oldest queued events, and the next event it gets says how many. The daemon's
// "stopping" event goes to every watcher as its last; the stream then ends with UNAVAILABLE.

#include <deque>
#include <mutex>

#include "daemon/rpc/microvol_service.h"
#include "pipeline/core/limits.h"

namespace microvol::daemon {

namespace {

class EventWriter final : public grpc::ServerWriteReactor<v1::Event> {
  public:
    EventWriter(EventBus& events, std::int64_t session) : events_(events), session_(session) {
        subscription_ = events_.subscribe([this](const DaemonEvent& e) { queue(e); });
        // First event: the subscription stands (serial 0, kind "watching"). A client that waits
        // for it can then read the current state knowing no later change will be missed.
        v1::Event watching;
        watching.set_kind("watching");
        watching.set_session_id(session_);
        watching.set_slice_index(-1);
        std::lock_guard lock(mutex_);
        pending_.push_front(std::move(watching));
        writeNextLocked();
    }

    void OnWriteDone(bool ok) override {
        std::lock_guard lock(mutex_);
        writing_ = false;
        if (!ok || cancelled_) {
            finishOnce(grpc::Status::CANCELLED);
            return;
        }
        writeNextLocked();
    }

    void OnCancel() override {
        std::lock_guard lock(mutex_);
        cancelled_ = true;
        if (!writing_) {
            finishOnce(grpc::Status::CANCELLED);
        }
    }

    void OnDone() override {
        events_.unsubscribe(subscription_);
        delete this;
    }

  private:
    // On the publisher's thread, under the bus lock: queue and maybe start a write, nothing more.
    void queue(const DaemonEvent& e) {
        const bool last = e.kind == EventKind::Stopping;
        if (!last && session_ != 0 && e.session != session_) {
            return;
        }
        std::lock_guard lock(mutex_);
        // Nothing follows "stopping": capture and processing threads still publish until the
        // daemon has stopped them, and a watcher must be able to rely on its last event.
        if (finished_ || closing_) {
            return;
        }
        if (pending_.size() >= kMaxQueuedEvents) {
            pending_.pop_front();
            ++lost_;
        }
        v1::Event out;
        out.set_serial(e.serial);
        out.set_kind(std::string(eventKindName(e.kind)));
        out.set_session_id(e.session);
        out.set_slice_index(e.sliceIndex);
        out.set_volume_version(e.volumeVersion);
        out.set_score(e.score);
        out.set_count(e.count);
        out.set_message(e.message);
        out.set_time_ns(
            std::chrono::duration_cast<std::chrono::nanoseconds>(e.time.time_since_epoch())
                .count());
        pending_.push_back(std::move(out));
        closing_ = closing_ || last;
        writeNextLocked();
    }

    void writeNextLocked() {
        if (closing_ && !writing_ && pending_.empty()) {
            finishOnce(grpc::Status(grpc::StatusCode::UNAVAILABLE, "microvold is stopping"));
        }
        if (writing_ || cancelled_ || finished_ || pending_.empty()) {
            return;
        }
        current_ = std::move(pending_.front());
        pending_.pop_front();
        current_.set_events_lost(lost_);
        lost_ = 0;
        writing_ = true;
        StartWrite(&current_);
    }

    void finishOnce(const grpc::Status& status) {
        if (!finished_) {
            finished_ = true;
            Finish(status);
        }
    }

    EventBus& events_;
    const std::int64_t session_;
    std::uint64_t subscription_ = 0;
    // Recursive: a gRPC reaction that ran inline inside StartWrite would lock it again.
    std::recursive_mutex mutex_;
    std::deque<v1::Event> pending_;
    v1::Event current_;
    std::uint64_t lost_ = 0;
    bool writing_ = false;
    bool cancelled_ = false;
    bool closing_ = false;  // the "stopping" event is queued: finish once it is written
    bool finished_ = false;
};

}  // namespace

grpc::ServerWriteReactor<v1::Event>* MicrovolService::WatchEvents(
    grpc::CallbackServerContext*, const v1::WatchEventsRequest* request) {
    return new EventWriter(parts_.events, request->session_id());
}

}  // namespace microvol::daemon
