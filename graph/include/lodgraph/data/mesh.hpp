// The mesh the stages share: an OpenMesh triangle mesh (half-edge) with per-corner UVs stored on
// half-edges, and per-face reflectance attributes stored as OpenMesh face properties so that
// deletion + garbage collection keeps them aligned with the faces.
//
// Per-face attributes (paper Sec. 4.2: per-triangle diffuse albedo, specular albedo, SGGX matrix):
//   albedo    RGB diffuse albedo in the working colour space (linear)
//   specular  RGB specular albedo (linear)
//   sggx      world-space SGGX matrix, 6 coefficients in Mitsuba 3's order Sxx, Syy, Szz, Sxy, Sxz, Syz
//   coverage  alpha coverage in [0,1] (1 = opaque)
//   material  index into Mesh::materials (-1: none)
//   macro     1 if the face is a macro-surface at the mesh's analysis resolution, 0 otherwise
//   source    index of the input face this face came from (-1: unknown)
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include "lodgraph/bytes.hpp"
#include "lodgraph/value.hpp"

namespace lodgraph {

struct MeshTraits : public OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
  typedef OpenMesh::Vec2f TexCoord2D;
  VertexAttributes(OpenMesh::Attributes::Status);
  HalfedgeAttributes(OpenMesh::Attributes::Status | OpenMesh::Attributes::TexCoord2D);
  EdgeAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status);
};
using TriMesh = OpenMesh::TriMesh_ArrayKernelT<MeshTraits>;

using Rgb = std::array<float, 3>;
// SGGX coefficients in Mitsuba 3's order: Sxx, Syy, Szz, Sxy, Sxz, Syz.
using Sggx = std::array<float, 6>;
enum SggxIndex { kSxx = 0, kSyy = 1, kSzz = 2, kSxy = 3, kSxz = 4, kSyz = 5 };

// A texture reference of a material, as named in the asset.
struct TextureRef {
  std::string path;        // resolved absolute (or asset-relative) path; empty: none
  std::string colorSpace;  // explicit colour space from the asset or a param; empty: resolve by rules
  bool operator==(const TextureRef&) const = default;
};

// A material as read from the asset (OBJ/MTL, glTF, ...). Baking turns it into per-face values.
struct Material {
  std::string name;
  Rgb diffuse{0.8f, 0.8f, 0.8f};   // Kd / baseColorFactor (multiplies map)
  Rgb specular{0.f, 0.f, 0.f};     // Ks / derived from metallic (multiplies map)
  float roughness = 0.5f;          // GGX alpha (multiplies map)
  float opacity = 1.f;             // d / baseColor alpha factor (multiplies map)
  float alphaCutoff = -1.f;        // >= 0: alpha-tested (MASK) at this cutoff; < 0: blended
  bool doubleSided = true;
  TextureRef diffuseMap, specularMap, roughnessMap, alphaMap, normalMap;
  std::string location;  // where it was defined, e.g. "tree.mtl:12"
  bool operator==(const Material&) const = default;
};

class Mesh {
 public:
  Mesh();
  Mesh(const Mesh& o);
  Mesh& operator=(const Mesh& o);

  TriMesh om;
  std::vector<Material> materials;
  std::string colorSpace;  // working colour space of the albedos (e.g. "lin_rec709", "ACEScg")
  std::string sourceName;  // file or node it came from (for messages)

  OpenMesh::FPropHandleT<Rgb> albedo;
  OpenMesh::FPropHandleT<Rgb> specular;
  OpenMesh::FPropHandleT<Sggx> sggx;
  OpenMesh::FPropHandleT<float> coverage;
  OpenMesh::FPropHandleT<int32_t> material;
  OpenMesh::FPropHandleT<uint8_t> macro;
  OpenMesh::FPropHandleT<int32_t> source;

  size_t faceCount() const { return om.n_faces(); }
  size_t vertexCount() const { return om.n_vertices(); }
  // Adds a triangle with default attributes; returns the face handle (invalid if OpenMesh refused
  // it as non-manifold: the caller must handle that, see nodes/io/ for the splitting policy).
  TriMesh::FaceHandle addTriangle(TriMesh::VertexHandle a, TriMesh::VertexHandle b, TriMesh::VertexHandle c);
  void setDefaultAttributes(TriMesh::FaceHandle f);
  double faceArea(TriMesh::FaceHandle f) const;
  // Axis-aligned bounds of the vertices (min, max). Empty mesh: both zero.
  std::pair<OpenMesh::Vec3d, OpenMesh::Vec3d> bounds() const;
  size_t memoryBytes() const;

 private:
  void addProperties();
  void bindProperties();
};

// Isotropic surface SGGX for a normal n and GGX roughness alpha: S = n nᵀ + α² (I − n nᵀ), plus eps·I.
Sggx surfaceSggx(const OpenMesh::Vec3d& n, double alpha, double eps = 1e-4);

void serializeMesh(const Mesh& m, ByteWriter& w);
std::shared_ptr<const Mesh> deserializeMesh(ByteReader& r);

LODGRAPH_VALUE_TYPE(Mesh, "Mesh");

}  // namespace lodgraph
