#include "expression_scene.h"

#include <memory>

#include "expr_lower.h"
#include "expr_tape.h"
#include "expr_vm.h"

namespace barcast {

Scene expression_file_scene(const std::string& path, int width, int height) {
  Scene s;
  s.width = width, s.height = height;
  s.camera.type = Camera::Type::Orthographic;
  s.camera.position = {0, 0, 1};
  s.camera.look_at = {0, 0, 0};
  s.camera.up = {0, 1, 0};
  s.camera.height = 2;
  s.camera.near = 0, s.camera.far = 2;
  s.tolerance = 2.0 / 1024;
  s.materials.push_back(Material{"default"});
  Light light;
  light.direction = {-1, -1, -2};
  s.lights.push_back(light);
  Node n;
  n.kind = NodeKind::Expression;
  n.expression = std::make_shared<const expr::Tape>(expr::negated(expr::read_vm(path)));
  n.material = 0;
  n.id = 1;
  n.where = path;
  expr::lower(n);
  s.root.kind = NodeKind::Union;
  s.root.children.push_back(std::move(n));
  return s;
}

}  // namespace barcast
