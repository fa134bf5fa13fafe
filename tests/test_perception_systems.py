"""Perception's LeafSystems in isolation, and the depth camera in a world."""

import math

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.sensors import ImageDepth32F

from quadstep.perception.camera import DepthProjector, X_TC
from quadstep.perception.grid import ElevationGrid, GridGeometry
from quadstep.perception.systems import (CostmapBuilder, ElevationMapper, TruthMapper)
from quadstep.scenario import CameraConfig, CostmapConfig, ElevationMapConfig

TRUNK_HEIGHT_M = 0.38


def stand_in_height(x, y):
    """Floor at 0 on |y| <= 0.6 with a step of 0.06 for x in [1.0, 1.3]."""
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    z = np.where((x >= 1.0) & (x <= 1.3), 0.06, 0.0)
    return np.where(np.abs(y) <= 0.6, z, -np.inf)


def floor_depth_image(camera: CameraConfig, X_WT: np.ndarray) -> ImageDepth32F:
    """The depth image of the floor z = 0 seen by the camera on a trunk at X_WT."""
    projector = DepthProjector(camera)
    X_WC = X_WT @ X_TC(camera)
    rays_W = projector._rays_C @ X_WC[:3, :3].T
    with np.errstate(divide="ignore"):
        depth = -X_WC[2, 3] / rays_W[:, 2]
    depth[(depth <= 0) | (depth > camera.depth_range[1])] = np.inf
    image = ImageDepth32F(camera.width, camera.height)
    image.mutable_data[:] = depth.reshape(camera.height, camera.width, 1).astype(np.float32)
    return image


def initialized(dut, fix):
    """A simulator of dut alone with its inputs fixed by fix(context), initialized."""
    simulator = Simulator(dut)
    fix(simulator.get_mutable_context())
    simulator.Initialize()
    return simulator


def test_costmap_builder_marks_a_gap_its_edges_and_the_distances_to_them():
    # Floor at 0 on 0.02 m cells, a gap across the window at x cells 15-19 (0.30-0.40 m)
    # whose floor is 0.30 m down, and a 0.02 m rise from cell 30 on (below the 0.025 m
    # threshold: no edge).
    dut = CostmapBuilder(CostmapConfig())
    context = dut.CreateDefaultContext()
    resolution = 0.02
    geometry = GridGeometry((0.01, 0.01), resolution, (40, 30))
    height = np.zeros((40, 30))
    height[15:20] = -0.30
    height[30:] = 0.02
    grid = ElevationGrid(geometry, height, np.full((40, 30), 1e-4))
    dut.GetInputPort("elevation_map").FixValue(context, grid)
    costmap = dut.GetOutputPort("foot_costmap").Eval(context)
    # Unsafe: the gap's edge cells (15, 19) and the floor cells beside them (14, 20) by the
    # height variation in their 3 x 3 neighbourhood, the gap's inner cells (16-18), whose
    # neighbourhood is level, by the hole test (0.30 m below the floor within 0.20 m).
    assert_array_equal(np.flatnonzero(costmap.unsafe.any(axis=1)), np.arange(14, 21))
    assert costmap.unsafe[14:21].all()
    assert_array_equal(costmap.known, True)
    # Distances along the middle column (y cell 15, 0.30 m from the window's sides): a cell
    # from each unsafe band, up to the window's border (outside it counts as unsafe).
    assert_allclose(costmap.distance_m[8:14, 15], [0.12, 0.10, 0.08, 0.06, 0.04, 0.02])
    assert_allclose(costmap.distance_m[14:21, 15], 0.0)
    assert_allclose(costmap.distance_m[21:26, 15], [0.02, 0.04, 0.06, 0.08, 0.10])
    assert_allclose(costmap.distance_m[0, 15], resolution)


def test_truth_mapper_follows_the_pose():
    config = ElevationMapConfig()
    dut = TruthMapper(stand_in_height, config, rate_hz=30.0, bounds_xy=(-1.0, 4.5, -0.6, 0.6))
    pose = RigidTransform(RollPitchYaw(0, 0, 0), [0.2, 0.0, TRUNK_HEIGHT_M])
    simulator = initialized(dut, lambda c: dut.GetInputPort("X_WB").FixValue(c, pose))
    context = simulator.get_context()
    grid = dut.GetOutputPort("elevation_map").Eval(context)
    # The window is centred 1 m ahead of the trunk.
    x0, x1, y0, y1 = grid.geometry.extent_xy
    assert_allclose([x0, x1, y0, y1], [-0.3, 2.7, -1.0, 1.0], atol=0.011)
    centers = grid.geometry.cell_centers()
    # A cell is known when it touches the walkway (|y| <= 0.6).
    y = centers[..., 1]
    known = (y - 0.01 <= 0.6) & (y + 0.01 >= -0.6)
    assert_allclose(grid.height_m[known & (np.abs(centers[..., 0] - 1.15) < 0.1)], 0.06)
    assert_array_equal(np.isfinite(grid.height_m), known)
    # A NaN pose keeps the last map.
    dut.GetInputPort("X_WB").FixValue(simulator.get_mutable_context(),
                                      RigidTransform(p=[np.nan, 0.0, 0.0]))
    simulator.AdvanceTo(0.1)
    assert dut.GetOutputPort("elevation_map").Eval(simulator.get_context()).geometry == grid.geometry


def test_elevation_mapper_maps_the_floor_and_survives_bad_input():
    camera, config = CameraConfig(), ElevationMapConfig()
    dut = ElevationMapper(camera, config, seed=0)
    X_WT = RigidTransform(RollPitchYaw(0, 0, 0.3), [0.5, 0.1, TRUNK_HEIGHT_M])
    image = floor_depth_image(camera, X_WT.GetAsMatrix4())

    def fix(context):
        dut.GetInputPort("depth_image").FixValue(context, image)
        dut.GetInputPort("X_WB").FixValue(context, X_WT)

    simulator = initialized(dut, fix)
    grid = dut.GetOutputPort("elevation_map").Eval(simulator.get_context())
    known = np.isfinite(grid.height_m)
    observed = grid.observed
    assert observed.sum() > 1500
    assert_allclose(grid.height_m[known], 0.0, atol=1e-4)
    assert (grid.variance_m2[observed] <= config.point_noise_floor ** 2).all()
    # The observed cells lie ahead of the trunk, along its heading (yaw 0.3).
    centers = grid.geometry.cell_centers() - [0.5, 0.1]
    ahead = centers[observed] @ [math.cos(0.3), math.sin(0.3)]
    assert ahead.min() > 0.3 and ahead.max() < 2.8
    # The ground under the trunk, which the camera cannot see, is assumed level.
    under = np.linalg.norm(centers, axis=-1) < 0.2
    assert grid.assumed[under].all() and not grid.observed[under].any()
    assert_allclose(grid.height_m[under], 0.0, atol=1e-9)
    # An empty image and a NaN pose leave the map as it is.
    context = simulator.get_mutable_context()
    empty = ImageDepth32F(camera.width, camera.height)
    empty.mutable_data[:] = np.inf
    dut.GetInputPort("depth_image").FixValue(context, empty)
    simulator.AdvanceTo(0.05)
    same = dut.GetOutputPort("elevation_map").Eval(simulator.get_context())
    assert_array_equal(np.isfinite(same.height_m), known)
    assert_array_equal(same.height_m[known], grid.height_m[known])
    dut.GetInputPort("depth_image").FixValue(context, image)
    dut.GetInputPort("X_WB").FixValue(context, RigidTransform(p=[np.nan, 0.0, 0.0]))
    simulator.AdvanceTo(0.1)
    same = dut.GetOutputPort("elevation_map").Eval(simulator.get_context())
    assert_array_equal(np.isfinite(same.height_m), known)


def test_depth_noise_is_seeded():
    camera = CameraConfig(depth_noise_coefficient=0.002)
    X_WT = RigidTransform([0.0, 0.0, TRUNK_HEIGHT_M])
    image = floor_depth_image(camera, X_WT.GetAsMatrix4())
    maps = []
    for seed in (4, 4, 5):
        dut = ElevationMapper(camera, ElevationMapConfig(), seed=seed)

        def fix(context):
            dut.GetInputPort("depth_image").FixValue(context, image)
            dut.GetInputPort("X_WB").FixValue(context, X_WT)
        maps.append(dut.GetOutputPort("elevation_map").Eval(initialized(dut, fix).get_context()))
    assert_array_equal(maps[0].height_m, maps[1].height_m)
    assert not np.array_equal(maps[0].height_m, maps[2].height_m)
    known = np.isfinite(maps[0].height_m)
    assert 0.0005 < np.std(maps[0].height_m[known]) < 0.01


BOX_SCENARIO = """
box_ahead:
  terrain:
    features:
    - !Box {center: [1.20, 0.15, 0.05], size: [0.20, 0.30, 0.10]}
"""


def test_camera_sees_the_box_where_the_scenario_puts_it():
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource
    from quadstep.perception.systems import AddPerception
    from quadstep.scenario import LoadScenarioFromString
    from quadstep.world import MakeWorld, StandDesiredState

    scenario = LoadScenarioFromString(BOX_SCENARIO, "box_ahead")
    builder = DiagramBuilder()
    world = MakeWorld(builder, scenario)
    stand = builder.AddSystem(ConstantVectorSource(StandDesiredState(world.plant, world.robot)))
    builder.Connect(stand.get_output_port(), world.plant.get_desired_state_input_port(world.robot))
    perception = AddPerception(builder, world, scenario, source="camera")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    context = simulator.get_context()
    mapper = perception["mapper"]
    grid = mapper.GetOutputPort("elevation_map").Eval(mapper.GetMyContextFromRoot(context))
    centers = grid.geometry.cell_centers()
    x, y = centers[..., 0], centers[..., 1]
    known = np.isfinite(grid.height_m)
    on_box = known & (np.abs(x - 1.20) < 0.08) & (np.abs(y - 0.15) < 0.13)
    assert on_box.sum() > 50
    assert_allclose(grid.height_m[on_box], 0.10, atol=0.002)
    floor = known & ~((np.abs(x - 1.20) < 0.13) & (np.abs(y - 0.15) < 0.18)) & (np.abs(y) < 0.55)
    assert floor.sum() > 1000
    assert_allclose(np.median(grid.height_m[floor]), 0.0, atol=0.001)
    assert np.percentile(np.abs(grid.height_m[floor]), 99) < 0.005
    costmap_system = perception["costmap"]
    costmap = costmap_system.GetOutputPort("foot_costmap").Eval(
        costmap_system.GetMyContextFromRoot(context))
    # The box's left and right edges (at y = 0 and 0.30) are unsafe, its top's middle is not.
    q = costmap.query([[1.20, 0.0], [1.20, 0.30], [1.10, 0.15], [1.20, 0.15]])
    assert_array_equal(q.unsafe, [True, True, True, False])
