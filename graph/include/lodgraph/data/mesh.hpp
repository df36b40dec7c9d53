// The mesh the stages share: an OpenMesh triangle mesh (half-edge connectivity, positions, per-corner UVs on
// half-edges) plus per-face reflectance attributes in columns of their own, indexed by face index.
//
// Copy-on-write topology: the OpenMesh part (connectivity, positions, UVs: "topology" below) is held by a
// shared pointer. Copying a Mesh shares it; om() reads it; editOm() first makes this Mesh's topology its own
// (copying it if another Mesh shares it). So a stage that only changes per-face attributes (baking, classifying,
// the prefilter replay) outputs a Mesh that shares its input's topology instead of copying it. A reference
// returned by editOm() stays valid until this Mesh is copied or assigned (do not mutate through it after that).
//
// Per-face attributes (paper Sec. 4.2: per-triangle diffuse albedo, specular albedo, SGGX matrix), one column
// each, size faceCount() (kept by addTriangle; after adding faces through editOm() call resizeAttributes()):
//   albedo    RGB diffuse albedo in the working colour space (linear)
//   specular  RGB specular albedo (linear)
//   sggx      world-space SGGX matrix, 6 coefficients in Mitsuba 3's order Sxx, Syy, Szz, Sxy, Sxz, Syz
//   coverage  alpha coverage in [0,1] (1 = opaque)
//   material  index into Mesh::materials (-1: none)
//   macro     1 if the face is a macro-surface at the mesh's analysis resolution, 0 otherwise
//   source    index of the input face this face came from (-1: unknown)
// OpenMesh's garbage collection does not know these columns: lodgraph code never deletes elements of a Mesh
// (stages build new meshes instead); a mesh with deleted elements is refused by the stages that care.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include "lodgraph/bytes.hpp"
#include "lodgraph/hash.hpp"
#include "lodgraph/memory.hpp"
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

// One per-face attribute column: values indexed by face handle or face index. Copying a column copies its
// values (so every Mesh a stage copies and writes owns its columns: writes and even non-const reads from many
// threads at once are safe). share() makes a column use another's values without a copy (the prefilter replay
// passes unchanged attributes through this way); a shared column makes its values its own on the first
// non-const access. Do not access a shared column non-const from several threads at once.
template <class T>
class FaceColumn {
 public:
  // The values' storage: large columns get 2 MiB pages (LargeArrayAllocator, lodgraph/memory.hpp).
  using Vector = std::vector<T, LargeArrayAllocator<T>>;
  FaceColumn() : v_(std::make_shared<Vector>()) {}
  FaceColumn(const FaceColumn& o) : v_(std::make_shared<Vector>(*o.v_)) {}
  FaceColumn& operator=(const FaceColumn& o) {
    if (this != &o) v_ = std::make_shared<Vector>(*o.v_);
    return *this;
  }
  T& operator[](TriMesh::FaceHandle f) { return own()[size_t(f.idx())]; }
  const T& operator[](TriMesh::FaceHandle f) const { return (*v_)[size_t(f.idx())]; }
  T& operator[](size_t i) { return own()[i]; }
  const T& operator[](size_t i) const { return (*v_)[i]; }
  T* data() { return own().data(); }
  const T* data() const { return v_->data(); }
  size_t size() const { return v_->size(); }
  Vector& values() { return own(); }
  const Vector& values() const { return *v_; }
  // Makes this column share o's values (no copy).
  void share(const FaceColumn& o) { v_ = o.v_; }
  bool sharesWith(const FaceColumn& o) const { return v_ == o.v_; }
  bool operator==(const FaceColumn& o) const { return *v_ == *o.v_; }

 private:
  Vector& own() {
    if (v_.use_count() > 1) v_ = std::make_shared<Vector>(*v_);
    return *v_;
  }
  std::shared_ptr<Vector> v_;
};

// Content hashes of a mesh's topology (XXH3-128), see Mesh::topologyHashes.
struct TopologyHashes {
  Hash128 geometry;  // vertex count, positions, face count, the corners (to-vertex ids) of the non-deleted faces
  Hash128 uv;        // face count, then the per-corner UVs of the non-deleted faces in corner order
  bool operator==(const TopologyHashes&) const = default;
};
// TopologyHashes, streamed: the vertex count, positions and face count first, then the corners of every
// non-deleted face in face order, corner order from the face's halfedge, given in blocks of any size (XXH3
// streams: the digest does not depend on the split). The one implementation of the definition
// (Mesh::topologyHashes, deserializeMesh and the Simplifier's corner pass use it).
class TopologyHasher {
 public:
  TopologyHasher(size_t vertexCount, const OpenMesh::Vec3d* positions, size_t faceCount);
  // The next n corners: corner i's to-vertex idx[i] and UV uv[i].
  void corners(const uint32_t* idx, const OpenMesh::Vec2f* uv, size_t n);
  TopologyHashes digest() const;

 private:
  Hasher g_, u_;
};

namespace detail {
// The shared, copy-on-write part of a Mesh (see the top of this file), with its memoized hashes.
struct MeshTopology {
  TriMesh om;
  mutable std::mutex mutex;
  mutable bool hashed = false;
  mutable TopologyHashes hashes;
  bool canonical = false;  // Mesh::connectivityIsCanonical
  MeshTopology() = default;
  MeshTopology(const MeshTopology& o) : om(o.om), canonical(o.canonical) {}  // the hashes are recomputed on demand
  MeshTopology& operator=(const MeshTopology&) = delete;
};
}  // namespace detail

class Mesh {
 public:
  Mesh();
  Mesh(const Mesh& o) = default;
  Mesh& operator=(const Mesh& o) = default;
  Mesh(Mesh&& o);
  Mesh& operator=(Mesh&& o);

  // The topology, read-only (shared with copies of this Mesh).
  const TriMesh& om() const { return topo_->om; }
  // The topology, writable: copies it first if another Mesh shares it; drops the memoized hashes and the
  // canonical-connectivity flag.
  TriMesh& editOm();
  // Makes the topology this Mesh's own (a copy if another Mesh shares it) without editing it: the copy keeps the
  // canonical-connectivity flag, its hashes are computed on first use (benchmarks use it for a cold input).
  void unshareTopology();
  // True if the connectivity is known to be canonical: the halfedge, vertex and face records are exactly those
  // that adding the faces, in face order, to a mesh of vertexCount() isolated vertices with add_face(c2, c0, c1)
  // gives, (c0, c1, c2) a face's corners from its halfedge, no element ever deleted. Then edges are numbered in
  // the order faces create them, the even halfedge of an edge belongs to the face that created it, and the
  // records of a connected component depend on that component's faces alone (add_face only reads and links
  // elements of the vertices it is given), so a stage rebuilding the mesh with some components unchanged can
  // copy theirs, renumbered (Simplify does). Set by the stages that build a mesh that way (ReadMesh's sequential
  // addTriangle, deserializeMesh and Simplify's output, both through TriConnectivityBuilder) with
  // markConnectivityCanonical(), right after building; cleared by editOm(). false says nothing about the mesh.
  bool connectivityIsCanonical() const { return topo_->canonical; }
  void markConnectivityCanonical() { topo_->canonical = true; }
  // Makes this Mesh use o's topology (shared). The attribute columns are not touched: the caller sizes them.
  void shareTopology(const Mesh& o) { topo_ = o.topo_; }
  bool sharesTopologyWith(const Mesh& o) const { return topo_ == o.topo_; }
  // Hashes of the topology, computed on first use and memoized on the (shared) topology; deserializeMesh
  // computes them while reading. Thread-safe on a const Mesh.
  TopologyHashes topologyHashes() const;
  // The memoized hashes, if they were computed already (nothing is computed here): true and *out set.
  bool memoizedTopologyHashes(TopologyHashes* out) const;
  // Memoizes h as this topology's hashes: only for a caller that has just computed them by the definition
  // (TopologyHasher over this very topology, as the Simplifier's corner pass does), so that a later
  // topologyHashes() on any Mesh sharing the topology (e.g. the baked mesh a PrefilterReplay checks) is free.
  void memoizeTopologyHashes(const TopologyHashes& h) const;

  std::vector<Material> materials;
  std::string colorSpace;  // working colour space of the albedos (e.g. "lin_rec709", "ACEScg")
  std::string sourceName;  // file or node it came from (for messages)

  FaceColumn<Rgb> albedo;
  FaceColumn<Rgb> specular;
  FaceColumn<Sggx> sggx;
  FaceColumn<float> coverage;
  FaceColumn<int32_t> material;
  FaceColumn<uint8_t> macro;
  FaceColumn<int32_t> source;

  size_t faceCount() const { return om().n_faces(); }
  size_t vertexCount() const { return om().n_vertices(); }
  // Adds a triangle with default attributes, corners a, b, c from the face's halfedge; returns the face handle
  // (invalid if OpenMesh refused it as non-manifold: the caller must handle that, see nodes/io/ for the
  // splitting policy). A mesh built by addTriangle alone (and add_vertex) has canonical connectivity (the caller
  // marks it: markConnectivityCanonical).
  TriMesh::FaceHandle addTriangle(TriMesh::VertexHandle a, TriMesh::VertexHandle b, TriMesh::VertexHandle c);
  void setDefaultAttributes(TriMesh::FaceHandle f);
  // Resizes every attribute column to faceCount(): new faces get the default attributes (source = own index).
  void resizeAttributes();
  // Every attribute column has faceCount() entries (serializeMesh throws std::logic_error otherwise).
  bool attributesConsistent() const;
  double faceArea(TriMesh::FaceHandle f) const;
  // Axis-aligned bounds of the vertices (min, max). Empty mesh: both zero.
  std::pair<OpenMesh::Vec3d, OpenMesh::Vec3d> bounds() const;
  size_t memoryBytes() const;

 private:
  std::shared_ptr<detail::MeshTopology> topo_;
  friend std::shared_ptr<const Mesh> deserializeMesh(ByteReader& r);
};

// The index of the first vertex with a non-finite coordinate (NaN, +inf, -inf), or -1 if every position is finite.
// One branch-free pass over the coordinates' exponent bits, then a search only if one is bad. Each stage that
// refuses such input (Simplify, classification, voxelization, rendering) names the vertex from it.
int64_t firstNonFiniteVertex(const TriMesh& om);

// Isotropic surface SGGX for a normal n and GGX roughness alpha: S = n nᵀ + α² (I − n nᵀ), plus eps·I.
Sggx surfaceSggx(const OpenMesh::Vec3d& n, double alpha, double eps = 1e-4);

void serializeMesh(const Mesh& m, ByteWriter& w);
std::shared_ptr<const Mesh> deserializeMesh(ByteReader& r);

LODGRAPH_VALUE_TYPE(Mesh, "Mesh");

}  // namespace lodgraph
