#include "daemon/session/session_editor.h"

#include <cmath>
#include <utility>

#include <fmt/format.h>

#include "daemon/session/stored_slices.h"
#include "pipeline/register/transform.h"

namespace microvol::daemon {

SessionEditor::SessionEditor(SliceStore& store, LiveSessions& sessions)
    : store_(store), sessions_(sessions) {}

Result<SliceRecord> SessionEditor::updateSlice(std::int64_t session, int index,
                                               const SliceUpdate& update) {
    auto record = store_.session(session);
    if (!record) {
        return tl::unexpected(record.error());
    }
    auto updated = store_.updateSlice(record->id, index, update);
    if (!updated) {
        return updated;
    }
    // Notes alone leave the volume as it is; a thickness alone re-stacks it (nothing is
    // registered or warped again); an exclusion rebuilds it.
    Status followed;
    if (update.excluded) {
        followed = sessions_.rebuild(*record);
    } else if (update.thicknessUm) {
        followed = sessions_.restack(*record, updated->id, *update.thicknessUm);
    }
    if (!followed) {
        return tl::unexpected(followed.error());
    }
    return updated;
}

Result<std::vector<SliceRecord>> SessionEditor::reorderSlices(
    std::int64_t session, const std::vector<std::int64_t>& order) {
    auto record = store_.session(session);
    if (!record) {
        return tl::unexpected(record.error());
    }
    if (auto ok = store_.reorderSlices(record->id, order); !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto ok = sessions_.rebuild(*record); !ok) {
        return tl::unexpected(ok.error());
    }
    return store_.slices(record->id);
}

Result<SessionRecord> SessionEditor::setProcessing(std::int64_t session,
                                                   const ProcessingParameters& parameters) {
    auto updated = store_.setProcessing(session, parameters);
    if (!updated) {
        return updated;
    }
    if (auto ok = sessions_.rebuild(*updated); !ok) {
        return tl::unexpected(ok.error());
    }
    return updated;
}

namespace {

// The transform `edit` makes of the slice's stored one (identity when it has none).
Result<pipeline::Transform2D> editedTransform(const SliceStore& store, const SliceRecord& slice,
                                              const TransformEdit& edit) {
    if (const auto* json = std::get_if<std::string>(&edit)) {
        return pipeline::transformFromJson(*json);
    }
    const auto& n = std::get<pipeline::TransformNudge>(edit);
    for (const auto& [name, value] :
         {std::pair{"scale_x", n.scaleX}, std::pair{"scale_y", n.scaleY},
          std::pair{"rotation_deg", n.rotationDeg}, std::pair{"skew", n.skew},
          std::pair{"tx", n.tx}, std::pair{"ty", n.ty}}) {
        if (!std::isfinite(value)) {
            return fail(ErrorCode::InvalidArgument, "nudge {} must be a finite number, got {}",
                        name, value);
        }
    }
    auto stored = store.transform(slice.id);
    if (!stored) {
        return tl::unexpected(stored.error());
    }
    auto current = *stored ? pipeline::transformFromJson((*stored)->toPreviousJson)
                           : Result<pipeline::Transform2D>(pipeline::Transform2D{});
    if (!current) {
        return current;
    }
    return pipeline::nudge(*current, n);
}

}  // namespace

Result<ProcessingResult> SessionEditor::setTransform(std::int64_t session, int index,
                                                     const TransformEdit& edit) {
    auto record = store_.session(session);
    if (!record) {
        return tl::unexpected(record.error());
    }
    if (index < 1) {
        return fail(ErrorCode::InvalidArgument,
                    "slice {}: only slices after the first have a transform to their neighbour",
                    index);
    }
    auto slice = store_.slice(record->id, index);
    auto previous = volumeNeighbour(store_, record->id, index);
    if (!slice || !previous) {
        return tl::unexpected(!slice ? slice.error() : previous.error());
    }
    auto transform = editedTransform(store_, *slice, edit);
    if (!transform) {
        return tl::unexpected(transform.error().withContext(fmt::format("slice {}", index)));
    }
    transform->provenance = pipeline::Provenance::Manual;
    if (auto inverse = transform->affine().inverse(); !inverse) {  // e.g. a scale nudged to 0
        return tl::unexpected(inverse.error().withContext(fmt::format("slice {}", index)));
    }
    auto reference = processedImage(store_, *previous);
    auto moving = processedImage(store_, *slice);
    if (!reference || !moving) {
        return tl::unexpected(!reference ? reference.error() : moving.error());
    }
    auto score = pipeline::alignmentScore(*reference, *moving, *transform);
    if (!score) {
        return tl::unexpected(score.error());
    }
    transform->score = *score;
    ProcessingResult result{pipeline::toJson(*transform), "manual", *score, false,
                            slice->zonesSource};
    if (auto ok = store_.storeTransform(slice->id, result); !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto ok = sessions_.rebuild(*record); !ok) {
        return tl::unexpected(ok.error());
    }
    return result;
}

Status SessionEditor::storeZones(std::int64_t session, std::int64_t sliceId,
                                 const ZoneRecord& outlines) {
    auto record = store_.session(session);
    if (!record) {
        return tl::unexpected(record.error());
    }
    if (auto ok = store_.storeZones(sliceId, outlines); !ok) {
        return ok;
    }
    return record->processing.zones ? sessions_.rebuild(*record) : Status{};
}

}  // namespace microvol::daemon
