// microvol render: a volume file or store ray-cast here (offline/render_file.h), or a session's
// live volume or a store on microvold (online/live_volume.h). The options are declared from the
// render parameter table (daemon/volume_parameters/render_fields.h), so both ways take the same
// names, help and defaults, and an option the API does not carry is refused with --session/--store
// instead of being dropped on the way.

#include <algorithm>
#include <filesystem>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <fmt/core.h>

#include "daemon/api/parameter_table.h"
#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/input_file.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/offline/render_file.h"
#include "daemon/cli/online/live_volume.h"
#include "daemon/cli/tables/parameter_options.h"
#include "daemon/volume_parameters/render_fields.h"

namespace microvol::cli {

namespace {

struct RenderOptions {
    VolumeInputOptions input;  // the VOLUME file or store (offline)
    std::int64_t session = 0;  // > 0: render the session's live volume on microvold
    std::string store;         // an OME-Zarr store on microvold's host, rendered there
    std::string output;
    std::string classifierFile;     // the classifier as JSON (classifier_json.h)
    pipeline::RenderParams params;  // the table's fields (daemon/volume_parameters/render_fields.h)
    ParameterTexts texts;           // its switches and choices, as typed
    pipeline::RenderSchedule schedule;  // --threads (offline)
    int repeat = 1;                     // offline
};

// The options of the request itself, beside the table's API fields.
bool reachesDaemon(const std::string& option) {
    static const std::set<std::string, std::less<>> request{"output", "session", "store",
                                                            "classifier-file"};
    const auto& fields = api::renderFields();
    return request.contains(option) ||
           std::any_of(fields.begin(), fields.end(), [&](const api::RenderField& f) {
               return !f.api.empty() && f.option == option;
           });
}

int renderOnline(const RenderOptions& o, const CLI::App& command, const std::string& classifierJson,
                 const std::vector<const api::RenderField*>& given) {
    for (const CLI::Option* option : command.get_options()) {
        if (option->count() > 0 && !option->get_lnames().empty() &&
            !reachesDaemon(option->get_lnames().front())) {
            return reportError("render",
                               Error(ErrorCode::InvalidArgument,
                                     fmt::format("--{} is not available through microvold "
                                                 "(--session, --store): render a volume file "
                                                 "offline for it",
                                                 option->get_lnames().front())));
        }
    }
    if (!o.input.path.empty() || (o.session > 0 && !o.store.empty())) {
        return reportError("render",
                           Error(ErrorCode::InvalidArgument,
                                 "give one of a VOLUME file, --session and --store, not several"));
    }
    v1::RenderRequest request;
    request.set_session_id(o.session);
    // The daemon resolves the path on its host (the socket is local, so that is this host).
    request.set_store_path(
        o.store.empty() ? "" : std::filesystem::absolute(o.store).lexically_normal().string());
    // Only what was given: the daemon's defaults are the same, and a classifier parameter sent
    // would stop the daemon fitting the classifier to the volume.
    api::toApi(given, o.params, request.mutable_parameters());
    request.mutable_parameters()->set_classifier_json(classifierJson);
    return renderThroughDaemon(request, o.output);
}

int renderOffline(const RenderOptions& o, std::string classifierJson,
                  const std::vector<const api::RenderField*>& given) {
    if (o.input.path.empty()) {
        return reportError("render", Error(ErrorCode::InvalidArgument,
                                           "give a VOLUME file, or --session for microvold's "
                                           "live volume"));
    }
    const auto classifierGiven = api::classifierFieldsAmong(given);
    if (!classifierJson.empty() && (classifierGiven.kind || classifierGiven.parameter)) {
        return reportError("render", Error(ErrorCode::InvalidArgument,
                                           "give --classifier-file or --classifier and its "
                                           "options, not both"));
    }
    return renderVolumeFile(FileRender{.input = o.input,
                                       .output = o.output,
                                       .params = o.params,
                                       .schedule = o.schedule,
                                       .classifierJson = std::move(classifierJson),
                                       .classifierFile = o.classifierFile,
                                       .fitClassifier = !classifierGiven.parameter,
                                       .repeat = o.repeat});
}

int runRender(RenderOptions& o, const CLI::App& command) {
    if (auto ok = readParameterTexts(api::renderFields(), o.texts, o.params); !ok) {
        return reportError("render", ok.error());
    }
    std::string classifierJson;
    if (!o.classifierFile.empty()) {
        // A classifier file is small: a few surfaces or materials.
        auto text = readInputFile(o.classifierFile, 1'000'000);
        if (!text) {
            return reportError("render", text.error());
        }
        classifierJson = *text;
    }
    const auto given = givenFields(api::renderFields(), command);
    return o.session > 0 || !o.store.empty() ? renderOnline(o, command, classifierJson, given)
                                             : renderOffline(o, std::move(classifierJson), given);
}

}  // namespace

Command addRenderCommand(CLI::App& app) {
    auto o = std::make_shared<RenderOptions>();
    CLI::App* sub = app.add_subcommand("render", "Ray-cast a volume into an RGBA PNG");
    sub->add_option("VOLUME", o->input.path, "OME-TIFF volume or OME-Zarr store (or --session)");
    addVolumeInputOptions(*sub, o->input);
    sub->add_option("--session", o->session,
                    "Render this session's live volume on microvold instead of a file");
    sub->add_option("--store", o->store,
                    "Render this OME-Zarr store on microvold (a path on its host beneath its "
                    "export roots), at the finest level its volume memory budget has room for");
    sub->add_option("-o,--output", o->output, "Output image (.png)")
        ->check(outputPath())
        ->required();
    addParameterOptions(*sub, api::renderFields(), o->params, o->texts);
    sub->add_option("--classifier-file", o->classifierFile,
                    "The classifier as JSON (several Levoy surfaces, Drebin materials; the form "
                    "a render reports); instead of --classifier and its options");
    sub->add_option("--threads", o->schedule.threads, "0 = all cores")->capture_default_str();
    sub->add_option("--repeat", o->repeat,
                    "Render R times (orbiting 1° each) and print the median time as JSON")
        ->capture_default_str();
    return Command{sub, [o, sub] { return runRender(*o, *sub); }};
}

}  // namespace microvol::cli
