// A small deterministic software rasterizer for previews of baked meshes (inspection output).
// Orthographic camera looking along `viewDirection`, framing the mesh's bounding sphere; z-buffered;
// colour(face) × simple Lambert shading (|n·l| with a head light, plus ambient), so both sides of
// open surfaces are lit. Pure scalar code, fixed traversal order: same input → same pixels.
#pragma once
#include <functional>
#include <string>

#include "lodgraph/data/image.hpp"
#include "lodgraph/data/mesh.hpp"

namespace lodgraph {

struct PreviewOptions {
  Rgb background{1.f, 1.f, 1.f};
  float ambient = 0.25f;   // fraction of the colour shown regardless of shading
  bool alpha = false;      // add an A channel (1 where a face was drawn)
};

// Returns a width×height RGB(A) image, top row first, linear values in [0,1]·colour.
// colour(f) < 0 in the first component skips the face (e.g. cut-out leaves).
Image renderPreview(const Mesh& m, const std::function<Rgb(int face)>& colour, int width, int height,
                    OpenMesh::Vec3d viewDirection = OpenMesh::Vec3d(0, 0, -1),
                    const PreviewOptions& opt = {});

// Encodes an image as an 8-bit PNG in memory (values clamped to [0,1]; `srgb` applies the sRGB
// transfer curve first, for linear images). Uses OIIO with an in-memory IOProxy.
std::string encodePng(const Image& im, bool srgb = true);

}  // namespace lodgraph
