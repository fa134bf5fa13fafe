"""Perception's LeafSystems: thin wrappers of the numpy functions in this package.

ElevationMapper (depth image + trunk pose -> ElevationGrid, Kalman-fused over frames),
TruthMapper (trunk pose -> ElevationGrid from the terrain's exact heights),
CostmapBuilder (ElevationGrid -> FootCostmap) and BodyPoseSelector (the plant's body
poses -> one body's X_WB). The maps live in the Context's abstract state and update
periodically at the camera's rate (and once at initialization).
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageDepth32F

from quadstep.errors import UsageError
from quadstep.interfaces import yaw_of_rotation
from quadstep.perception.camera import AddDepthCamera, DepthProjector
from quadstep.perception.costmap import build_costmap
from quadstep.perception.elevation_map import map_depth_frame, window_geometry
from quadstep.perception.grid import ElevationGrid, GridGeometry
from quadstep.perception.truth_map import TruthMapCache, truth_elevation_grid


class _DefaultWindow:
    """A small window for default values (real ones come from the elevation map)."""
    forward_offset = 0.0
    resolution = 0.02
    length_x = 0.1
    length_y = 0.1
    lattice_offset = 0.5


def _pose_xy_yaw(X_WB: RigidTransform):
    """(xy, yaw) of a pose; NaN when the pose is not finite."""
    X = X_WB.GetAsMatrix4()
    if not np.all(np.isfinite(X)):
        return np.array([np.nan, np.nan]), np.nan, X
    return X[:2, 3].copy(), float(yaw_of_rotation(X[:3, :3])), X


class ElevationMapper(LeafSystem):
    """The elevation map from the depth camera, fused over frames (Fankhauser-style).

    .. pydrake_system::

        name: ElevationMapper
        input_ports:
        - depth_image
        - X_WB
        output_ports:
        - elevation_map

    ``depth_image`` is an ImageDepth32F (m) from the RgbdSensor on the trunk;
    ``X_WB`` the trunk's pose (RigidTransform) at the same instant. Every 1/rate_hz s
    (and at initialization) the window moves with the trunk (shared cells kept), the
    frame's points are fused, the unknown cells the camera looked at are marked
    (``in_view``: no ground there, so their neighbours are at an edge) and the ground
    under the robot that the camera has never seen is assumed level (``assumed``) until
    observed (elevation_map.map_depth_frame). A non-finite pose or an empty image
    leaves the map as it is. ``elevation_map`` is an ElevationGrid (AbstractValue).

    Args:
        camera_config: quadstep.scenario.CameraConfig (intrinsics, rate, mount, noise).
        map_config: quadstep.scenario.ElevationMapConfig.
        seed: draws the depth noise (frame k uses the generator seeded with (seed, k)).
    """

    def __init__(self, camera_config, map_config, seed: int = 0):
        super().__init__()
        self._camera_config = camera_config
        self._map_config = map_config
        self._seed = int(seed)
        self._projector = DepthProjector(
            camera_config, map_config.self_filter_box,
            decimation=(map_config.points_per_cell, map_config.resolution,
                        map_config.floor_below_trunk))
        self._period_s = 1.0 / float(camera_config.rate_hz)
        self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F()))
        self.DeclareAbstractInputPort("X_WB", AbstractValue.Make(RigidTransform()))
        initial = ElevationGrid.unknown(window_geometry((0.0, 0.0), 0.0, map_config),
                                        track_view=True)
        self._grid_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period_s, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)
        self.DeclareStateOutputPort("elevation_map", self._grid_index)

    def _update(self, context, state):
        X = self.get_input_port(1).Eval(context).GetAsMatrix4()
        if not np.all(np.isfinite(X)):
            return EventStatus.DidNothing()
        grid = context.get_abstract_state(self._grid_index).get_value()
        image = self.get_input_port(0).Eval(context)
        depth = np.asarray(image.data).reshape(image.height(), image.width())
        frame = int(round(context.get_time() / self._period_s))
        rng = (np.random.default_rng([self._seed, frame])
               if self._camera_config.depth_noise_coefficient > 0 else None)
        updated = map_depth_frame(grid, self._projector, depth, X, self._map_config, rng)
        state.get_mutable_abstract_state(self._grid_index).set_value(updated)
        return EventStatus.Succeeded()


class TruthMapper(LeafSystem):
    """The ground-truth elevation map: the same grid, filled from the terrain's exact heights.

    .. pydrake_system::

        name: TruthMapper
        input_ports:
        - X_WB
        output_ports:
        - elevation_map

    The window follows ``X_WB`` (the trunk's pose) like ElevationMapper's, updating at
    `rate_hz`; a non-finite pose keeps the last window. The window's origin is the
    system's (discrete) state, and the map is computed from it when read, once per
    window: the map itself is no state (Drake copies abstract state at every update of
    its system, twice; a ground-truth map is a function of its window).

    Args:
        height_fn: vectorised terrain height (x, y) -> z, -inf = no ground
            (quadstep.terrain.Terrain3D.height_at).
        map_config: quadstep.scenario.ElevationMapConfig.
        rate_hz: update rate (the camera's, so both modes behave alike).
        bounds_xy: (x_min, x_max, y_min, y_max) of the terrain to sample once at
            construction (None: sample every window afresh, e.g. open ground).
    """

    def __init__(self, height_fn, map_config, rate_hz: float = 30.0, bounds_xy=None):
        super().__init__()
        self._height_fn = height_fn
        self._map_config = map_config
        self._cache = None
        if bounds_xy is not None:
            margin_x, margin_y = map_config.length_x, map_config.length_y
            x0, x1, y0, y1 = bounds_xy
            self._cache = TruthMapCache(height_fn, (x0 - margin_x, x1 + margin_x,
                                                    y0 - margin_y, y1 + margin_y), map_config)
        self.DeclareAbstractInputPort("X_WB", AbstractValue.Make(RigidTransform()))
        self._initial = ElevationGrid.unknown(window_geometry((0.0, 0.0), 0.0, map_config))
        self._shape = self._initial.geometry.shape
        # [1 once a window is set (0: the initial unknown map), its origin x, y (m)].
        self._window_index = self.DeclareDiscreteState(np.array([0.0, 0.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / float(rate_hz), 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclareAbstractOutputPort(
            "elevation_map", lambda: AbstractValue.Make(self._initial), self._calc_map,
            prerequisites_of_calc={self.discrete_state_ticket(self._window_index)})

    def window(self, geometry) -> ElevationGrid:
        """The ground truth of one window (from the cache when it covers it)."""
        if self._cache is not None:
            return self._cache.window(geometry)
        return truth_elevation_grid(self._height_fn, None, self._map_config, geometry=geometry)

    def _calc_map(self, context, output):
        has_window, x, y = context.get_discrete_state(self._window_index).value()
        output.set_value(self._initial if not has_window else self.window(
            GridGeometry((x, y), self._map_config.resolution, self._shape)))

    def _update(self, context, discrete_state):
        xy, yaw, _ = _pose_xy_yaw(self.get_input_port(0).Eval(context))
        if not (np.all(np.isfinite(xy)) and np.isfinite(yaw)):
            return EventStatus.DidNothing()
        origin = window_geometry(xy, yaw, self._map_config).origin_xy
        has_window, x, y = context.get_discrete_state(self._window_index).value()
        if has_window and (x, y) == origin:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._window_index).SetFromVector([1.0, *origin])
        return EventStatus.Succeeded()


class CostmapBuilder(LeafSystem):
    """The foot costmap of an elevation map.

    .. pydrake_system::

        name: CostmapBuilder
        input_ports:
        - elevation_map
        output_ports:
        - foot_costmap

    ``foot_costmap`` is a FootCostmap (AbstractValue): unsafe cells (unknown, or a
    height variation above the threshold in any direction, or in a hole) and each
    cell's distance to the nearest unsafe one (m). It is recomputed only when the
    elevation map changes.

    Args:
        costmap_config: quadstep.scenario.CostmapConfig.
    """

    def __init__(self, costmap_config):
        super().__init__()
        self._config = costmap_config
        self._map_port = self.DeclareAbstractInputPort(
            "elevation_map",
            AbstractValue.Make(ElevationGrid.unknown(window_geometry((0, 0), 0, _DefaultWindow))))
        empty = build_costmap(self._map_port.Allocate().get_value(), costmap_config)
        self.DeclareAbstractOutputPort(
            "foot_costmap", lambda: AbstractValue.Make(empty), self._calc_costmap,
            prerequisites_of_calc={self._map_port.ticket()})

    def _calc_costmap(self, context, output):
        grid = self._map_port.Eval(context)
        output.set_value(build_costmap(grid, self._config))


class BodyPoseSelector(LeafSystem):
    """One body's pose out of the plant's body poses.

    .. pydrake_system::

        name: BodyPoseSelector
        input_ports:
        - body_poses
        output_ports:
        - X_WB

    Args:
        plant: the MultibodyPlant whose get_body_poses_output_port() feeds body_poses.
        body: the body (e.g. the trunk).
    """

    def __init__(self, plant, body):
        super().__init__()
        self._body_index = int(body.index())
        self._poses_port = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate())
        self.DeclareAbstractOutputPort(
            "X_WB", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose,
            prerequisites_of_calc={self._poses_port.ticket()})

    def _calc_pose(self, context, output):
        output.set_value(self._poses_port.Eval(context)[self._body_index])


def AddTrunkSensors(builder, world, scenario, camera: bool = True):
    """Adds the trunk's pose (system "trunk_pose", port "X_WB") and the depth camera.

    Args:
        builder: the DiagramBuilder that holds `world`.
        world: what quadstep.world.MakeWorld returned (plant, scene_graph, robot).
        scenario: its camera section configures the RgbdSensor.
        camera: add the depth camera ("depth_camera", port "depth_image_32f") too.

    Returns:
        dict with the "pose" system and, with camera, the "camera" system.
    """

    plant = world.plant
    trunk = plant.GetBodyByName("trunk", world.robot)
    pose = builder.AddSystem(BodyPoseSelector(plant, trunk))
    pose.set_name("trunk_pose")
    builder.Connect(plant.get_body_poses_output_port(), pose.get_input_port())
    systems = {"pose": pose}
    if camera:
        systems["camera"] = AddDepthCamera(builder, world.scene_graph, plant, "trunk",
                                           scenario.camera, world.robot)
    return systems


def AddMapping(builder, scenario, terrain, X_WB_port, depth_image_port=None,
               source: str = "camera", seed: int = 0):
    """Adds the map (camera or ground truth) and the costmap builder, fed by the given ports.

    Args:
        builder: the DiagramBuilder.
        scenario: the Scenario (camera, elevation_map and costmap sections).
        terrain: the Terrain3D whose exact heights the "truth" map reads.
        X_WB_port: an output port of the trunk's pose (RigidTransform).
        depth_image_port: an output port of the depth image (ImageDepth32F, m); "camera" only.
        source: "camera" (ElevationMapper) or "truth" (TruthMapper).
        seed: the depth noise's seed.

    Returns:
        dict with the "mapper" and "costmap" systems; the map is on mapper's
        "elevation_map" port, the costmap on costmap's "foot_costmap" port.
    """

    if source == "camera":
        mapper = builder.AddSystem(ElevationMapper(scenario.camera, scenario.elevation_map, seed))
        builder.Connect(depth_image_port, mapper.GetInputPort("depth_image"))
    elif source == "truth":
        bounds = (None if terrain.open_ground else
                  (terrain.x_min, terrain.x_max, -terrain.half_width, terrain.half_width))
        mapper = builder.AddSystem(TruthMapper(terrain.height_at, scenario.elevation_map,
                                               scenario.camera.rate_hz, bounds))
    else:
        raise UsageError(f"map source must be 'camera' or 'truth', got '{source}'")
    mapper.set_name(f"{source}_elevation_mapper")
    builder.Connect(X_WB_port, mapper.GetInputPort("X_WB"))
    costmap = builder.AddSystem(CostmapBuilder(scenario.costmap))
    costmap.set_name("costmap_builder")
    builder.Connect(mapper.GetOutputPort("elevation_map"), costmap.GetInputPort("elevation_map"))
    return {"mapper": mapper, "costmap": costmap}


def AddPerception(builder, world, scenario, source: str = "camera", seed: int = 0):
    """Adds the trunk's sensors, the map (camera or ground truth) and the costmap builder,
    wired to the world (AddTrunkSensors, then AddMapping).

    Args:
        builder: the DiagramBuilder that holds `world`.
        world: what quadstep.world.MakeWorld returned (plant, scene_graph, robot, terrain).
        scenario: the Scenario (camera, elevation_map and costmap sections).
        source: "camera" (RgbdSensor + ElevationMapper) or "truth" (TruthMapper).
        seed: the depth noise's seed.

    Returns:
        dict with "mapper", "costmap", "pose" and (camera) "camera" systems; the map is
        on mapper's "elevation_map" port, the costmap on costmap's "foot_costmap" port.
    """
    systems = AddTrunkSensors(builder, world, scenario, camera=(source == "camera"))
    camera = systems.get("camera")
    systems.update(AddMapping(
        builder, scenario, world.terrain, systems["pose"].get_output_port(),
        camera.GetOutputPort("depth_image_32f") if camera is not None else None,
        source=source, seed=seed))
    return systems
