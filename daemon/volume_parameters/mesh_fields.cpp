#include "daemon/volume_parameters/mesh_fields.h"

namespace microvol::api {

const std::vector<MeshField>& meshFields() {
    using P = pipeline::MeshParams;
    static const std::vector<MeshField> fields{
        {"source", "source", "Mesh: density (an iso-surface), labels (the nuclei) or zones",
         MeshField::Choice{+[](const P& p) { return pipeline::meshSourceName(p.source); },
                           +[](P& p, std::string_view name) {
                               return assignParsed(pipeline::parseMeshSource(name), p.source);
                           }}},
        {"iso", "level", "Mesh: iso level, gray 0-255", +[](P& p) -> double& { return p.level; }},
        {"inside", "inside", "Mesh: which side of the level is inside, below|above",
         MeshField::Choice{+[](const P& p) { return pipeline::meshInsideName(p.inside); },
                           +[](P& p, std::string_view name) {
                               return assignParsed(pipeline::parseMeshInside(name), p.inside);
                           }}},
        {"label", "label", "Mesh from labels or zones: only this label (0 = any)",
         +[](P& p) -> int& { return p.label; }},
        {"decimate", "decimate",
         "Mesh: level of detail, the volume reduced by this factor in x and y (1..16)",
         +[](P& p) -> int& { return p.decimate; }},
    };
    return fields;
}

}  // namespace microvol::api
