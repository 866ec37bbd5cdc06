#pragma once
/// The scene tree as the user describes it: primitives in their own frames, CSG constructors over
/// children, and an affine transform on every node that applies to its whole subtree.
#include <memory>
#include <string>
#include <vector>

#include <glm/mat4x4.hpp>

#include "freeform.h"
#include "grid_object.h"
#include "height_grid.h"
#include "polynomial.h"
#include "quadric.h"

namespace barcast {

namespace expr {
struct Tape;
}

enum class NodeKind {
  Quadric,        ///< any quadric, including the named primitives (sphere, cylinder, ...)
  Polynomial,     ///< algebraic surface of any degree
  Freeform,       ///< base quadric + perturbations
  Grid,           ///< object-array: an OpenVDB float grid (level set or fog volume)
  HeightGrid,     ///< object-array: a terrain of heights from an image, a closed solid
  Expression,     ///< any closed-form formula of x, y, z (expr::Tape), positive inside
  Union,          ///< max of children
  Intersection,   ///< min of children
  Difference,     ///< first child minus the others: min(f0, -f1, ...)
  Complement,     ///< -f
  RUnion,         ///< R-function union with parameter alpha (alpha = 1: max)
  RIntersection,  ///< R-function intersection with parameter alpha (alpha = 1: min)
  RDifference,    ///< R-intersection with the complement of the second child
  BlendUnion,     ///< R0 union plus a0 / (1 + (f1/a1)^2 + (f2/a2)^2)
  Displace,       ///< first child (true value) plus a0 times the second, an expression (a displacement texture)
};

struct Node;

/// What expr::lowered() made of an Expression node's tape (expr_lower.h), asked once where the node
/// is made (expr::lower), so frames do not lower it again. `tried` false: not asked; then the
/// renderer asks per frame.
struct LoweredExpression {
  bool tried = false;
  std::shared_ptr<const Node> tree;  ///< null: the tape is not lowerable
};

struct Node {
  NodeKind kind = NodeKind::Union;
  Quadric quadric;
  Polynomial polynomial;
  Freeform freeform;
  std::shared_ptr<const GridObject> grid;
  std::shared_ptr<const HeightGrid> height_grid;
  std::shared_ptr<const expr::Tape> expression;
  LoweredExpression lowered;  ///< Expression: its tape as quadric and polynomial CSG, if it is one
  std::vector<Node> children;
  double alpha = 0, a0 = 0, a1 = 1, a2 = 1;  ///< R-function parameter; blend a0, a1, a2
  glm::dmat4 to_parent{1.0};  ///< affine map of this node's frame into its parent's
  /// The object frame textures are mapped in, in this node's frame. Primitives placed along an
  /// axis undo the rotation that placement implies, so a mapping's axes are the scene's (y up)
  /// while its origin is the primitive's centre, apex or vertex.
  glm::dmat4 texture_frame{1.0};
  int material = -1;          ///< index into Scene::materials; -1 inherits from the parent
  int id = 0;                 ///< object id written to the id AOV; 0 inherits from the parent
  std::string where;          ///< JSON path of the node, for messages
};

}  // namespace barcast
