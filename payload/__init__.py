"""The payload the robots carry: a rigid pymunk body held by compliant pins at the robots'
end-effectors (:mod:`payload.world`), its shape (:mod:`payload.shape`), the static obstacles
(:mod:`payload.obstacles`), overlap tests (:mod:`payload.geometry`) and the force-sharing
metrics of a recording (:mod:`payload.metrics`). Pure: no processes, no files."""

from payload.obstacles import OBSTACLES, Obstacle
from payload.shape import SHAPES, Shape
from payload.world import Friction, PayloadBody, PayloadWorld, PinJoint

__all__ = ["OBSTACLES", "SHAPES", "Friction", "Obstacle", "PayloadBody", "PayloadWorld",
           "PinJoint", "Shape"]
