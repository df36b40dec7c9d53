// ExportClassification helper (Loubet & Neyret 2017, Fig. 6 pictures): the PLY carries one colour
// per face matching the macro flag, and the PNG is a valid image; bad params are rejected.
#include <cstring>

#include "classify/ExportClassification.hpp"
#include "classify/MacroSurfaces.hpp"
#include "lodgraph/error.hpp"
#include "test_classify_support.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using namespace lodgraph::classify_test;

TEST(ClassifyExport, PlyColoursMatchFlagsAndPngIsValid) {
  Tris s = icosphere(10.0, 3);
  s.append(cylinder(0.1, 5.0, 6, 30));
  Mesh m = toMesh(s);
  Interrupter intr;
  auto res = classify::classifyMacroSurfaces(m, 1.0, intr);
  ASSERT_GT(res.macroFaces, 0u);
  ASSERT_LT(res.macroFaces, m.faceCount());
  for (size_t f = 0; f < m.faceCount(); ++f) m.macro[TriMesh::FaceHandle(int(f))] = res.macro[f];
  FileSet fs = classificationFiles(m, "out/cls", 64);
  ASSERT_EQ(fs.files.size(), 2u);
  EXPECT_EQ(fs.files[0].path, "out/cls.ply");
  EXPECT_EQ(fs.files[1].path, "out/cls.png");
  const std::string& ply = fs.files[0].bytes;
  ASSERT_NE(ply.find("element face " + std::to_string(m.faceCount())), std::string::npos);
  ASSERT_NE(ply.find("binary_little_endian"), std::string::npos);
  // Face records (attributes off): uchar count, 3 × int32, uchar r, g, b = 16 bytes, at the end.
  const size_t nf = m.faceCount();
  ASSERT_GE(ply.size(), nf * 16);
  const Rgb g = classificationColour(true), r = classificationColour(false);
  const uint8_t gr = uint8_t(g[0] * 255 + 0.5f), gg = uint8_t(g[1] * 255 + 0.5f), rr = uint8_t(r[0] * 255 + 0.5f);
  const size_t base = ply.size() - nf * 16;
  for (size_t f = 0; f < nf; ++f) {
    const unsigned char* rec = reinterpret_cast<const unsigned char*>(ply.data() + base + f * 16);
    ASSERT_EQ(rec[0], 3);
    if (res.macro[f]) {
      EXPECT_EQ(rec[13], gr);
      EXPECT_EQ(rec[14], gg);
    } else {
      EXPECT_EQ(rec[13], rr);
    }
  }
  const std::string& png = fs.files[1].bytes;
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(std::memcmp(png.data(), "\x89PNG\r\n\x1a\n", 8), 0);
  // Deterministic bytes.
  FileSet again = classificationFiles(m, "out/cls", 64);
  EXPECT_EQ(again.files[0].bytes, ply);
  EXPECT_EQ(again.files[1].bytes, png);
  EXPECT_THROW(classificationFiles(m, "", 64), ParamError);
  EXPECT_THROW(classificationFiles(m, "x", 2), ParamError);
}
