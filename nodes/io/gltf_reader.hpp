// glTF 2.0 reader (.gltf / .glb) via tinygltf (libtinygltf-dev; JSON via nlohmann, images not decoded).
//
// Geometry: every mesh primitive of the default scene (else scene 0, else all root nodes) in mode
// TRIANGLES / TRIANGLE_STRIP / TRIANGLE_FAN, transformed by its node's world matrix (matrix or
// T·R·S, parents first); mirrored transforms flip the winding. POSITION, TEXCOORD_0 (float or
// normalised integers), indices (u8/u16/u32); sparse accessors are refused (InputError).
// Materials (metallic-roughness) → Material, documented split:
//   diffuse  = baseColorFactor.rgb · (1 − metallic)          map: baseColorTexture
//   specular = 0.04 · (1 − metallic) + metallic · baseColor   map: baseColorTexture when metallic > 0
//              (the map multiplies the whole factor: the dielectric 4% is scaled by the texel too)
//   GGX α    = roughnessFactor²; with metallicRoughnessTexture, Material::roughness holds the
//              perceptual factor and α = (factor · G texel)² (the per-texel metallic in B is not
//              used: a warning names the material)
//   alpha    = baseColorFactor.a (× baseColorTexture alpha) for alphaMode MASK (alphaCutoff, default
//              0.5) and BLEND; OPAQUE ignores alpha
//   normalTexture → normal map; doubleSided kept. baseColorTexture gets the colour-space hint "srgb_tx"
//   (glTF mandates sRGB), used when the OCIO config knows that name or alias.
// Embedded images (data URIs, GLB buffer views) are written content-addressed to
// $TMPDIR/lodgraph-gltf-images/ so the texture system can open them by path.
#pragma once
#include <string>

#include "io/mesh_soup.hpp"

namespace lodgraph::io {

MeshSoup readGltf(const std::string& path, Interrupter& intr);
// External buffer files a .gltf names (absolute paths), for cache keys.
std::vector<std::string> gltfExternalBuffers(const std::string& path);

}  // namespace lodgraph::io
