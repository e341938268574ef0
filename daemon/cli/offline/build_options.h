#pragma once

// The options of `microvol build`, shared with `microvol batch`, which runs the same build as
// jobs: one definition, one set of defaults, and one resolution of them into the pipeline's
// parameters, so that a batch makes the volume `build` makes.

#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>

#include "daemon/cli/offline/chain_options.h"
#include "daemon/cli/offline/series_zones.h"
#include "pipeline/core/error.h"
#include "pipeline/register/register.h"
#include "pipeline/register/stack_alignment.h"
#include "pipeline/register/transform.h"

namespace microvol::cli {

struct BuildOptions {
    std::vector<std::string> inputs;
    std::string thickness;
    double pixelSize = 0;
    // --register: the session's registration names (daemon::parseRegistration).
    std::string registration{daemon::registrationName(daemon::ProcessingParameters{}.registration)};
    std::string reference = "middle";
    // The 2D chain, and in its record the registration's rules.
    ChainOptions chain;
    bool segment = false;
    ZoneOptions zones;
    std::string output;
    std::string transformsOut;
    // build's: where slices wait for the reference slice ("" = the output's directory).
    std::string spillDir;
};

// Registers the inputs and every option of the build itself: thickness, pixel size,
// registration, reference, the 2D chain, --segment and the zones (not -o or --transforms-out,
// which each command words for itself).
void addBuildOptions(CLI::App& command, BuildOptions& options);

// One thickness for all `count` slices or one per slice ("5" or "5,5,7"), each in (0, 1000] µm.
Result<std::vector<double>> parseThicknesses(const std::string& text, std::size_t count);
// "first", "middle" or a slice index.
Result<pipeline::ReferenceChoice> parseReference(const std::string& text);
// The pixel size in (0, 1000] µm.
Status checkPixelSize(double um);

// The series' 2D chain: the options' parameters with the threshold given, or Otsu's suggestion
// on `first` (the first slice as read); nuclei merged only with --segment.
Result<ResolvedChain> buildChain(const BuildOptions& options, const cv::Mat& first);
// Whether the slices are registered (--register other than none).
bool registers(const BuildOptions& options);
// The registration's model and rules (for a registration other than "none").
Result<pipeline::RegistrationParams> buildRegistration(const BuildOptions& options);

// Whether -o names an OME-Zarr store (.zarr) rather than an OME-TIFF file.
bool writesOmeZarr(const std::string& output);
// InvalidArgument unless -o names a volume: an OME-TIFF (.tif, .tiff) or an OME-Zarr store.
Status checkVolumeOutput(const std::string& output);

// One slice as a registered build reports it (--transforms-out), build's and a batch's alike.
struct SliceReport {
    std::string source;  // the section's file
    double thicknessUm = 0;
    pipeline::Transform2D toPrevious;        // as the series places it
    pipeline::Transform2D toReference;       // into the volume's frame
    std::optional<std::string> zonesSource;  // with zones: "own", "slice J" or ""
};
// The --transforms-out JSON: {"slices": [...]} in order; an unregistered build gives no slices
// (null).
std::string transformsReport(const std::vector<SliceReport>& slices);
// The registrations an expert should review, one line each on stderr ("<prefix>: slice K ...").
void printReviewNotes(const std::vector<SliceReport>& slices, const std::string& prefix);

}  // namespace microvol::cli
