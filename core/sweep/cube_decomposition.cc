#include "core/sweep/cube_decomposition.h"

#include <algorithm>
#include <bit>
#include <cstdlib>
#include <utility>

namespace mmt::cube {
namespace {

Offset12 CornerOffset(int c) { return {12 * (c & 1), 12 * ((c >> 1) & 1), 12 * ((c >> 2) & 1)}; }

struct CodeTables {
  int pair[8][8] = {};
  int triple[8][8][8] = {};
  Offset12 offset[kNumCodes] = {};

  CodeTables() {
    for (int c = 0; c < 8; ++c) offset[c] = CornerOffset(c);
    int n = 0;
    for (int a = 0; a < 8; ++a) {
      for (int b = a + 1; b < 8; ++b) {
        pair[a][b] = pair[b][a] = n;
        const Offset12 p = CornerOffset(a), q = CornerOffset(b);
        offset[8 + n] = {(p.x + q.x) / 2, (p.y + q.y) / 2, (p.z + q.z) / 2};
        ++n;
      }
    }
    n = 0;
    for (int a = 0; a < 8; ++a) {
      for (int b = a + 1; b < 8; ++b) {
        for (int c = b + 1; c < 8; ++c) {
          const int perm[6][3] = {{a, b, c}, {a, c, b}, {b, a, c}, {b, c, a}, {c, a, b}, {c, b, a}};
          for (const auto& p : perm) triple[p[0]][p[1]][p[2]] = n;
          const Offset12 p = CornerOffset(a), q = CornerOffset(b), r = CornerOffset(c);
          offset[36 + n] = {(p.x + q.x + r.x) / 3, (p.y + q.y + r.y) / 3, (p.z + q.z + r.z) / 3};
          ++n;
        }
      }
    }
    offset[92] = {6, 6, 6};
    for (int c = 0; c < 8; ++c) {
      Offset12 s = CornerOffset(c);
      for (int bit : {1, 2, 4}) {
        const Offset12 q = CornerOffset(c ^ bit);
        s.x += q.x;
        s.y += q.y;
        s.z += q.z;
      }
      offset[93 + c] = {s.x / 4, s.y / 4, s.z / 4};
    }
  }
};

const CodeTables& Tables() {
  static const CodeTables* const tables = new CodeTables();
  return *tables;
}

using Vec = std::array<int64_t, 3>;

Vec Pos(int code) {
  const Offset12 o = Tables().offset[code];
  return {o.x, o.y, o.z};
}

Vec Sub(const Vec& a, const Vec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec Cross(const Vec& a, const Vec& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
int64_t Dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// Normal (unnormalised) of triangle (a, b, c) by the right-hand rule.
Vec Normal(int a, int b, int c) { return Cross(Sub(Pos(b), Pos(a)), Sub(Pos(c), Pos(a))); }

uint8_t U8(int v) { return static_cast<uint8_t>(v); }

// A face piece: a polygon (3 or 4 codes, cyclic) of one class.
struct FacePiece {
  enum Kind { kTriangle, kQuad, kKite } kind;
  uint8_t cls;
  std::array<uint8_t, 4> v;
};

// A segment inside a face separating the pieces of two classes.
struct FaceSegment {
  uint8_t p, q;
  uint8_t cls_a, cls_b;
  uint8_t corner_a;  // a face corner of class cls_a, strictly on cls_a's side of the segment
};

// The face-intrinsic split of triangle (a, b, c) by the classes of its corners.
void SplitFace(int a, int b, int c, const std::array<uint8_t, 8>& classes,
               std::vector<FacePiece>* pieces, std::vector<FaceSegment>* segments) {
  const uint8_t ka = classes[a], kb = classes[b], kc = classes[c];
  if (ka == kb && kb == kc) {
    pieces->push_back({FacePiece::kTriangle, ka, {U8(a), U8(b), U8(c), 0}});
    return;
  }
  if (ka != kb && kb != kc && ka != kc) {
    const uint8_t f = U8(FaceCode(a, b, c));
    const uint8_t mab = U8(EdgeCode(a, b)), mbc = U8(EdgeCode(b, c)), mca = U8(EdgeCode(c, a));
    pieces->push_back({FacePiece::kKite, ka, {U8(a), mab, f, mca}});
    pieces->push_back({FacePiece::kKite, kb, {U8(b), mbc, f, mab}});
    pieces->push_back({FacePiece::kKite, kc, {U8(c), mca, f, mbc}});
    segments->push_back({mab, f, ka, kb, U8(a)});
    segments->push_back({mbc, f, kb, kc, U8(b)});
    segments->push_back({mca, f, kc, ka, U8(c)});
    return;
  }
  // Two classes: s is the singleton, u and w share the other class.
  int s, u, w;
  if (kb == kc) {
    s = a, u = b, w = c;
  } else if (ka == kc) {
    s = b, u = c, w = a;
  } else {
    s = c, u = a, w = b;
  }
  const uint8_t msu = U8(EdgeCode(s, u)), msw = U8(EdgeCode(s, w));
  pieces->push_back({FacePiece::kTriangle, classes[s], {U8(s), msu, msw, 0}});
  pieces->push_back({FacePiece::kQuad, classes[u], {U8(u), U8(w), msw, msu}});
  segments->push_back({msu, msw, classes[s], classes[u], U8(s)});
}

// Splits a planar quad (cyclic q0..q3) into two triangles along the diagonal that starts at
// its smallest vertex in the global order.
std::array<std::array<uint8_t, 3>, 2> SplitQuad(const std::array<uint8_t, 4>& q) {
  int m = 0;
  for (int i = 1; i < 4; ++i) {
    if (CodeLess(q[i], q[m])) m = i;
  }
  if (m == 0 || m == 2) return {{{q[0], q[1], q[2]}, {q[0], q[2], q[3]}}};
  return {{{q[1], q[2], q[3]}, {q[1], q[3], q[0]}}};
}

std::vector<std::array<uint8_t, 3>> Triangulate(const FacePiece& piece) {
  switch (piece.kind) {
    case FacePiece::kTriangle:
      return {{piece.v[0], piece.v[1], piece.v[2]}};
    case FacePiece::kQuad: {
      const auto t = SplitQuad(piece.v);
      return {t[0], t[1]};
    }
    case FacePiece::kKite:
      // Corner v0, centroid v2: split along v0-v2.
      return {{piece.v[0], piece.v[1], piece.v[2]}, {piece.v[0], piece.v[2], piece.v[3]}};
  }
  return {};
}

VolumeCell MakeTet(uint8_t cls, uint8_t a, uint8_t b, uint8_t c, uint8_t d) {
  if (Orient(a, b, c, d) < 0) std::swap(b, c);
  return {CellType::kTet, cls, {a, b, c, d, 0, 0}};
}

VolumeCell MakePyramid(uint8_t cls, const std::array<uint8_t, 4>& q, uint8_t apex) {
  if (Orient(q[0], q[1], q[2], apex) > 0) {
    return {CellType::kPyramid, cls, {q[0], q[1], q[2], q[3], apex, 0}};
  }
  return {CellType::kPyramid, cls, {q[0], q[3], q[2], q[1], apex, 0}};
}

// Prism with triangles (a0,a1,a2), (b0,b1,b2) and edges ai-bi.
VolumeCell MakePrism(uint8_t cls, std::array<uint8_t, 3> a, std::array<uint8_t, 3> b) {
  if (Orient(a[0], a[1], a[2], b[0]) < 0) {
    std::swap(a[1], a[2]);
    std::swap(b[1], b[2]);
  }
  return {CellType::kPrism, cls, {a[0], a[1], a[2], b[0], b[1], b[2]}};
}

// Three tetrahedra filling a prism, each quad split from its smallest vertex (Dompierre et al.).
void SplitPrism(const VolumeCell& prism, std::vector<VolumeCell>* out) {
  int m = 0;
  for (int i = 1; i < 6; ++i) {
    if (CodeLess(prism.v[i], prism.v[m])) m = i;
  }
  // Relabel so that the smallest vertex is a[0]: rotate the triangles, swap them if needed.
  const int top = m >= 3 ? 3 : 0, bottom = 3 - top, r = m % 3;
  const std::array<uint8_t, 3> a = {prism.v[top + r], prism.v[top + (r + 1) % 3],
                                    prism.v[top + (r + 2) % 3]};
  const std::array<uint8_t, 3> b = {prism.v[bottom + r], prism.v[bottom + (r + 1) % 3],
                                    prism.v[bottom + (r + 2) % 3]};
  // a[0] is the smallest vertex: quads (a0,a1,b1,b0) and (a2,a0,b0,b2) split from a0.
  out->push_back(MakeTet(prism.cls, a[0], b[0], b[1], b[2]));
  // Quad (a1,a2,b2,b1): diagonal a1-b2 or a2-b1.
  uint8_t qmin = a[1];
  for (uint8_t v : {a[2], b[2], b[1]}) {
    if (CodeLess(v, qmin)) qmin = v;
  }
  if (qmin == a[1] || qmin == b[2]) {
    out->push_back(MakeTet(prism.cls, a[0], a[1], a[2], b[2]));
    out->push_back(MakeTet(prism.cls, a[0], a[1], b[2], b[1]));
  } else {
    out->push_back(MakeTet(prism.cls, a[0], a[1], a[2], b[1]));
    out->push_back(MakeTet(prism.cls, a[0], a[2], b[2], b[1]));
  }
}

void AddCell(const VolumeCell& cell, CubePieces* out) {
  out->mixed.push_back(cell);
  switch (cell.type) {
    case CellType::kTet:
      out->pure.push_back(cell);
      break;
    case CellType::kPrism:
      SplitPrism(cell, &out->pure);
      break;
    case CellType::kPyramid: {
      const auto t = SplitQuad({cell.v[0], cell.v[1], cell.v[2], cell.v[3]});
      for (const auto& tri : t) out->pure.push_back(MakeTet(cell.cls, tri[0], tri[1], tri[2], cell.v[4]));
      break;
    }
  }
}

// Orients triangle (a,b,c) so that its normal points away from `inside` (a code position off
// its plane) and appends it with classes (inner -> outer).
void AddOrientedTri(uint8_t a, uint8_t b, uint8_t c, int inside, uint8_t inner, uint8_t outer,
                    std::vector<SurfaceTri>* out) {
  if (Dot(Normal(a, b, c), Sub(Pos(inside), Pos(a))) > 0) std::swap(b, c);
  out->push_back({{a, b, c}, inner, outer});
}

// Appends a quad (cyclic) oriented so its normal points away from `inside`.
void AddOrientedQuad(std::array<uint8_t, 4> q, int inside, uint8_t inner, uint8_t outer,
                     std::vector<CellFace>* out) {
  if (Dot(Normal(q[0], q[1], q[2]), Sub(Pos(inside), Pos(q[0]))) > 0) std::swap(q[1], q[3]);
  out->push_back({4, q, inner, outer});
}

void AddTriFace(const SurfaceTri& t, std::vector<CellFace>* out) {
  out->push_back({3, {t.v[0], t.v[1], t.v[2], 0}, t.inner, t.outer});
}

// The cube face (2*axis + side) that holds all three corners, or -1.
int CubeFaceOf(int a, int b, int c) {
  for (int axis = 0; axis < 3; ++axis) {
    const int bit = 1 << axis;
    const int sa = (a & bit) != 0, sb = (b & bit) != 0, sc = (c & bit) != 0;
    if (sa == sb && sb == sc) return 2 * axis + sa;
  }
  return -1;
}

}  // namespace

int EdgeCode(int a, int b) { return 8 + Tables().pair[a][b]; }
int FaceCode(int a, int b, int c) { return 36 + Tables().triple[a][b][c]; }

int TetCentroidCode(const std::array<uint8_t, 4>& corners) {
  for (int c : corners) {
    int adjacent = 0;
    for (int d : corners) adjacent += std::popcount(static_cast<unsigned>(c ^ d)) == 1;
    if (adjacent == 3) return 93 + c;
  }
  return 92;
}

Offset12 CodeOffset(int code) { return Tables().offset[code]; }

bool CodeIsInterior(int code) {
  const Offset12 o = CodeOffset(code);
  auto inside = [](int v) { return v > 0 && v < 12; };
  return inside(o.x) && inside(o.y) && inside(o.z);
}

bool CodeLess(int a, int b) {
  const Offset12 p = CodeOffset(a), q = CodeOffset(b);
  if (p.z != q.z) return p.z < q.z;
  if (p.y != q.y) return p.y < q.y;
  return p.x < q.x;
}

int64_t Orient(int a, int b, int c, int d) {
  return Dot(Normal(a, b, c), Sub(Pos(d), Pos(a)));
}

std::array<std::array<uint8_t, 4>, 5> CubeTets(int parity) {
  // Corners whose popcount parity equals the base parity are globally even.
  static constexpr uint8_t kEven[4] = {0, 3, 5, 6}, kOdd[4] = {1, 2, 4, 7};
  const uint8_t* central = parity == 0 ? kEven : kOdd;
  const uint8_t* apex = parity == 0 ? kOdd : kEven;
  std::array<std::array<uint8_t, 4>, 5> tets;
  tets[0] = {central[0], central[1], central[2], central[3]};
  for (int t = 0; t < 4; ++t) {
    const uint8_t c = apex[t];
    tets[t + 1] = {c, U8(c ^ 1), U8(c ^ 2), U8(c ^ 4)};
  }
  return tets;
}

std::vector<ClassTri> TriangulateFace(int a, int b, int c, const std::array<uint8_t, 8>& classes) {
  std::vector<FacePiece> pieces;
  std::vector<FaceSegment> segments;
  SplitFace(a, b, c, classes, &pieces, &segments);
  std::vector<ClassTri> out;
  for (const FacePiece& piece : pieces) {
    for (const auto& t : Triangulate(piece)) out.push_back({t, piece.cls});
  }
  return out;
}

void SplitTet(const std::array<uint8_t, 4>& corners, const std::array<uint8_t, 8>& classes,
              CubePieces* out) {
  const uint8_t* n = corners.data();
  // Faces of the tetrahedron, each with the corner opposite to it.
  const int faces[4][4] = {{n[1], n[2], n[3], n[0]},
                           {n[0], n[2], n[3], n[1]},
                           {n[0], n[1], n[3], n[2]},
                           {n[0], n[1], n[2], n[3]}};
  // Box pieces: faces on the cube's boundary, oriented away from the tetrahedron; for the mixed
  // cells, quads stay whole.
  for (const auto& f : faces) {
    const int cube_face = CubeFaceOf(f[0], f[1], f[2]);
    if (cube_face < 0) continue;
    for (const ClassTri& t : TriangulateFace(f[0], f[1], f[2], classes)) {
      AddOrientedTri(t.v[0], t.v[1], t.v[2], f[3], t.cls, kOutsideClass, &out->box[cube_face]);
    }
    std::vector<FacePiece> pieces;
    std::vector<FaceSegment> segments;
    SplitFace(f[0], f[1], f[2], classes, &pieces, &segments);
    for (const FacePiece& piece : pieces) {
      if (piece.kind == FacePiece::kQuad) {
        AddOrientedQuad(piece.v, f[3], piece.cls, kOutsideClass, &out->mixed_box[cube_face]);
      } else {
        for (const auto& t : Triangulate(piece)) {
          std::vector<SurfaceTri> one;
          AddOrientedTri(t[0], t[1], t[2], f[3], piece.cls, kOutsideClass, &one);
          AddTriFace(one[0], &out->mixed_box[cube_face]);
        }
      }
    }
  }


  uint8_t distinct[4];
  int nd = 0;
  for (int i = 0; i < 4; ++i) {
    const uint8_t k = classes[n[i]];
    if (std::find(distinct, distinct + nd, k) == distinct + nd) distinct[nd++] = k;
  }

  if (nd == 1) {
    AddCell(MakeTet(distinct[0], n[0], n[1], n[2], n[3]), out);
    return;
  }

  if (nd == 2) {
    int group[2][4], size[2] = {0, 0};
    for (int i = 0; i < 4; ++i) {
      const int g = classes[n[i]] == distinct[0] ? 0 : 1;
      group[g][size[g]++] = n[i];
    }
    if (size[0] != 2) {
      // Case I: corner v alone against w1, w2, w3.
      const int g = size[0] == 1 ? 0 : 1;
      const int v = group[g][0];
      const int* w = group[1 - g];
      const uint8_t cv = classes[v], cw = classes[w[0]];
      const uint8_t m[3] = {U8(EdgeCode(v, w[0])), U8(EdgeCode(v, w[1])), U8(EdgeCode(v, w[2]))};
      AddOrientedTri(m[0], m[1], m[2], v, cv, cw, &out->surface);
      AddTriFace(out->surface.back(), &out->mixed_interface);
      AddCell(MakeTet(cv, U8(v), m[0], m[1], m[2]), out);
      AddCell(MakePrism(cw, {m[0], m[1], m[2]}, {U8(w[0]), U8(w[1]), U8(w[2])}), out);
      return;
    }
    // Case II: v1, v2 against w1, w2; the quad of the four midpoints is planar.
    const int v1 = group[0][0], v2 = group[0][1], w1 = group[1][0], w2 = group[1][1];
    const uint8_t cv = classes[v1], cw = classes[w1];
    const uint8_t m11 = U8(EdgeCode(v1, w1)), m12 = U8(EdgeCode(v1, w2));
    const uint8_t m22 = U8(EdgeCode(v2, w2)), m21 = U8(EdgeCode(v2, w1));
    for (const auto& t : SplitQuad({m11, m12, m22, m21})) {
      AddOrientedTri(t[0], t[1], t[2], v1, cv, cw, &out->surface);
    }
    // Between the two prisms the quad stays whole.
    AddOrientedQuad({m11, m12, m22, m21}, v1, cv, cw, &out->mixed_interface);
    AddCell(MakePrism(cv, {U8(v1), m11, m12}, {U8(v2), m21, m22}), out);
    AddCell(MakePrism(cw, {U8(w1), m11, m21}, {U8(w2), m12, m22}), out);
    return;
  }

  // Cases III and IV: cones from the centroid over the face-intrinsic pieces.
  const uint8_t centroid = U8(TetCentroidCode(corners));
  for (const auto& f : faces) {
    std::vector<FacePiece> pieces;
    std::vector<FaceSegment> segments;
    SplitFace(f[0], f[1], f[2], classes, &pieces, &segments);
    for (const FaceSegment& s : segments) {
      AddOrientedTri(centroid, s.p, s.q, s.corner_a, s.cls_a, s.cls_b, &out->surface);
      AddTriFace(out->surface.back(), &out->mixed_interface);
    }
    for (const FacePiece& piece : pieces) {
      if (piece.kind == FacePiece::kQuad) {
        AddCell(MakePyramid(piece.cls, piece.v, centroid), out);
      } else {
        for (const auto& t : Triangulate(piece)) {
          AddCell(MakeTet(piece.cls, t[0], t[1], t[2], centroid), out);
        }
      }
    }
  }
}

CubePieces SplitCube(int parity, const std::array<uint8_t, 8>& classes) {
  CubePieces out;
  for (const auto& tet : CubeTets(parity)) SplitTet(tet, classes, &out);
  return out;
}

}  // namespace mmt::cube
