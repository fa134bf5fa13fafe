"""Foot contact forces from the plant's contact results (what Aliengo's foot sensors report)."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem

from quadstep import aliengo


def foot_forces_from_contact_results(contact_results, calf_body_indices) -> np.ndarray:
    """(4,) magnitude of the contact force on each foot (FL, FR, RL, RR), N.

    Args:
        contact_results: a ContactResults (point contact).
        calf_body_indices: the four calf BodyIndex values (the foot spheres belong to them).
    """
    forces = np.zeros(3 * 4).reshape(4, 3)
    leg_of = {int(index): leg for leg, index in enumerate(calf_body_indices)}
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        a, b = int(info.bodyA_index()), int(info.bodyB_index())
        if b in leg_of:
            forces[leg_of[b]] += info.contact_force()
        elif a in leg_of:
            forces[leg_of[a]] -= info.contact_force()
    return np.sqrt(np.sum(forces * forces, axis=1))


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
        self._calves = [plant.GetBodyByName(name, robot).index()
                        for name in aliengo.CALF_BODY_NAMES]
        self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self.DeclareVectorOutputPort("foot_forces", 4, self._calc_foot_forces)

    def _calc_foot_forces(self, context, output: BasicVector):
        results = self.get_input_port(0).Eval(context)
        output.SetFromVector(foot_forces_from_contact_results(results, self._calves))
