#include "daemon/cli/offline/batch_plan.h"

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/input_file.h"
#include "daemon/cli/offline/series_zones.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/file_list.h"

namespace microvol::cli {

namespace fs = std::filesystem;

namespace {

constexpr int kPlanVersion = 1;

// The build's own parser: every option of `microvol build`, so a plan means what build means.
struct BuildParser {
    CLI::App app{"build"};
    BuildOptions options;
    BuildParser() {
        addBuildOptions(app, options);
        app.add_option("-o,--output", options.output)->check(outputPath())->required();
        app.add_option("--transforms-out", options.transformsOut)->check(outputPath());
    }
};

// The parsed options as arguments again, inputs and output as given here: what the plan keeps.
std::vector<std::string> argumentsOf(const CLI::App& app, const std::vector<fs::path>& inputs,
                                     const std::string& output) {
    std::vector<std::string> args;
    for (const auto& input : inputs) {
        args.push_back(input.string());
    }
    for (const CLI::Option* option : app.get_options()) {
        if (option->count() == 0 || option->get_positional() || option->get_name() == "--help") {
            continue;
        }
        const std::string name = option->get_name();
        if (option->get_expected_max() == 0) {  // a flag
            args.push_back(name);
            continue;
        }
        if (option == app.get_option("-o")) {
            args.insert(args.end(), {name, output});
            continue;
        }
        for (const auto& value : option->results()) {
            args.push_back(name);
            args.push_back(value);
        }
    }
    return args;
}

// An --outlines value INDEX=FILE with FILE absolute (a value without '=' is left as it is:
// checkZoneOptions refuses it).
std::string absoluteOutline(const std::string& item) {
    const auto equals = item.find('=');
    if (equals == std::string::npos) {
        return item;
    }
    return item.substr(0, equals + 1) +
           fs::absolute(item.substr(equals + 1)).lexically_normal().string();
}
std::string absoluteFile(const std::string& file) {
    return file.empty() ? file : fs::absolute(file).lexically_normal().string();
}

// The files among a build's arguments that tasks read or write elsewhere (--outlines,
// --zone-table, --transforms-out values) made absolute, in the arguments and the options.
void absoluteFiles(std::vector<std::string>& args) {
    for (std::size_t i = 0; i + 1 < args.size(); ++i) {
        if (args[i] == "--outlines") {
            args[i + 1] = absoluteOutline(args[i + 1]);
        } else if (args[i] == "--zone-table" || args[i] == "--transforms-out") {
            args[i + 1] = absoluteFile(args[i + 1]);
        }
    }
}
void absoluteFiles(BuildOptions& options) {
    for (auto& item : options.zones.outlines) {
        item = absoluteOutline(item);
    }
    options.zones.table = absoluteFile(options.zones.table);
    options.transformsOut = absoluteFile(options.transformsOut);
}

}  // namespace

Result<BatchStage> parseBatchStage(const std::string& name) {
    if (name == "chain") {
        return BatchStage::Chain;
    }
    if (name == "pairs") {
        return BatchStage::Pairs;
    }
    if (name == "stack") {
        return BatchStage::Stack;
    }
    return fail(ErrorCode::InvalidArgument, "stage '{}' is unknown (valid: chain, pairs, stack)",
                name);
}

const char* batchStageName(BatchStage stage) {
    switch (stage) {
        case BatchStage::Chain:
            return "chain";
        case BatchStage::Pairs:
            return "pairs";
        case BatchStage::Stack:
            return "stack";
    }
    return "?";
}

fs::path BatchPlan::processedPath(int index) const {
    return work / "slices" / fmt::format("{:04}.tif", index);
}
fs::path BatchPlan::nucleiPath(int index) const {
    return work / "slices" / fmt::format("{:04}-nuclei.png", index);
}
fs::path BatchPlan::enhancedPath(int index) const {
    return work / "slices" / fmt::format("{:04}-enhanced.tif", index);
}
fs::path BatchPlan::zonedPath(int index) const {
    return work / "stack" / fmt::format("{:04}.tif", index);
}
fs::path BatchPlan::zoneLabelsPath(int index) const {
    return work / "stack" / fmt::format("{:04}-zones.png", index);
}
fs::path BatchPlan::pairsPath(int index) const {
    return work / "pairs" / fmt::format("{:04}.json", index);
}

bool BatchPlan::done(BatchStage stage, int index) const {
    std::error_code ec;
    switch (stage) {
        case BatchStage::Chain:
            return fs::exists(processedPath(index), ec) &&
                   (!options.segment || fs::exists(nucleiPath(index), ec)) &&
                   (!zones() || fs::exists(enhancedPath(index), ec));
        case BatchStage::Pairs:
            return fs::exists(pairsPath(index), ec);
        case BatchStage::Stack:  // a store's metadata is written last; a file renamed whole
            return fs::exists(writesOmeZarr(options.output) ? output() / ".zattrs" : output(), ec);
    }
    return false;
}

std::vector<int> BatchPlan::missing(BatchStage stage) const {
    std::vector<int> out;
    if (stage == BatchStage::Stack) {
        if (!done(stage)) {
            out.push_back(0);
        }
        return out;
    }
    if (stage == BatchStage::Pairs && !registers()) {
        return out;
    }
    for (int k = stage == BatchStage::Pairs ? 1 : 0; k < slices(); ++k) {
        if (!done(stage, k)) {
            out.push_back(k);
        }
    }
    return out;
}

Result<BatchPlan> planFromArgs(const fs::path& work, std::vector<std::string> args) {
    BuildParser parser;
    std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 takes them so
    try {
        parser.app.parse(reversed);
    } catch (const CLI::ParseError& e) {
        return fail(ErrorCode::InvalidArgument, "build arguments: {}", e.what());
    }
    BatchPlan plan;
    plan.work = fs::absolute(work).lexically_normal();
    plan.options = parser.options;
    if (auto ok = checkVolumeOutput(plan.options.output); !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto ok = checkPixelSize(plan.options.pixelSize); !ok) {
        return tl::unexpected(ok.error());
    }
    std::vector<fs::path> given(plan.options.inputs.begin(), plan.options.inputs.end());
    auto files = pipeline::expandSliceInputs(given);
    if (!files) {
        return tl::unexpected(files.error());
    }
    for (const auto& file : *files) {
        plan.inputs.push_back(fs::absolute(file).lexically_normal());
    }
    auto thicknesses = parseThicknesses(plan.options.thickness, plan.inputs.size());
    if (!thicknesses) {
        return tl::unexpected(thicknesses.error());
    }
    plan.thicknesses = std::move(*thicknesses);
    // Refused here, not by the stack task after every chain and pairs task has run.
    if (auto ok = checkZoneOptions(plan.options.zones, plan.inputs.size()); !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto reference = parseReference(plan.options.reference); !reference) {
        return tl::unexpected(reference.error());
    }
    plan.options.output = fs::absolute(plan.options.output).lexically_normal().string();
    // Tasks run elsewhere, in other directories: every path absolute, every input named.
    plan.buildArgs = argumentsOf(parser.app, plan.inputs, plan.options.output);
    absoluteFiles(plan.buildArgs);
    absoluteFiles(plan.options);
    plan.options.inputs.clear();
    for (const auto& input : plan.inputs) {
        plan.options.inputs.push_back(input.string());
    }
    return plan;
}

Result<BatchPlan> loadPlan(const fs::path& work) {
    std::error_code ec;
    const fs::path file = work / "plan.json";
    if (!fs::exists(file, ec)) {
        return fail(ErrorCode::NotFound, "{}: no batch plan", file.string());
    }
    auto text = readInputFile(file.string());
    if (!text) {
        return tl::unexpected(text.error());
    }
    std::vector<std::string> args;
    try {
        const auto j = nlohmann::json::parse(*text);
        if (j.value("version", 0) != kPlanVersion) {
            return fail(ErrorCode::InvalidArgument, "{}: plan version {} (this microvol: {})",
                        file.string(), j.value("version", 0), kPlanVersion);
        }
        args = j.at("build_args").get<std::vector<std::string>>();
    } catch (const nlohmann::json::exception& e) {
        return fail(ErrorCode::DataLoss, "{}: not a batch plan: {}", file.string(), e.what());
    }
    auto plan = planFromArgs(work, args);
    if (!plan) {
        return tl::unexpected(plan.error().withContext(file.string()));
    }
    return plan;
}

Status savePlan(const BatchPlan& plan) {
    std::error_code ec;
    for (const char* dir : {"slices", "pairs", "stack", "logs"}) {
        fs::create_directories(plan.work / dir, ec);
        if (ec) {
            return fail(ErrorCode::Io, "{}: {}", (plan.work / dir).string(), ec.message());
        }
    }
    const nlohmann::json j{
        {"version", kPlanVersion}, {"slices", plan.slices()}, {"build_args", plan.buildArgs}};
    return pipeline::writeTextFile(plan.work / "plan.json", j.dump(2));
}

}  // namespace microvol::cli
