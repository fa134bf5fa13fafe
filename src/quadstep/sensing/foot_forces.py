"""Foot contact forces from the plant's contact results (what Aliengo's foot sensors report)."""

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem

from quadstep import aliengo


def foot_forces_from_contact_results(contact_results, calf_body_indices) -> np.ndarray:
    """(4,) magnitude of the contact force on each foot (FL, FR, RL, RR), N.

    Args:
        contact_results: a ContactResults (point contact).
        calf_body_indices: the four calf BodyIndex values (the foot spheres belong to them),
            or a dict from int(BodyIndex) to leg.
    """
    leg_of = calf_body_indices if isinstance(calf_body_indices, dict) else {
        int(index): leg for leg, index in enumerate(calf_body_indices)}
    forces = [None, None, None, None]
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        leg = leg_of.get(int(info.bodyB_index()))
        if leg is not None:
            f = info.contact_force()
        else:
            leg = leg_of.get(int(info.bodyA_index()))
            if leg is None:
                continue
            f = -info.contact_force()  # the force on the foot (body A)
        forces[leg] = f if forces[leg] is None else forces[leg] + f
    # math.sqrt: the same correctly rounded square root as numpy's, on a Python float.
    return np.array([0.0 if f is None else math.sqrt(f @ f) for f in forces])


class FootContactForces(LeafSystem):
    """The magnitude of the contact force on each foot.

    .. pydrake_system::

        name: FootContactForces
        input_ports:
        - contact_results
        output_ports:
        - foot_forces

    Args:
        plant: the finalised MultibodyPlant.
        robot: the robot's ModelInstanceIndex.
    """

    def __init__(self, plant, robot):
        super().__init__()
        self._calves = {int(plant.GetBodyByName(name, robot).index()): leg
                        for leg, name in enumerate(aliengo.CALF_BODY_NAMES)}
        self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self.DeclareVectorOutputPort("foot_forces", 4, self._calc_foot_forces)

    def _calc_foot_forces(self, context, output: BasicVector):
        results = self.get_input_port(0).Eval(context)
        output.SetFromVector(foot_forces_from_contact_results(results, self._calves))
