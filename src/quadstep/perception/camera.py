"""The top-mounted depth camera: a Drake RgbdSensor on the trunk, and depth image -> points.

The camera looks like a RealSense D435's depth stream (424 x 240 at 30 Hz, 87 x 58
degree field of view) mounted on the front top of the trunk and pitched down. It
renders with RenderEngineVtk through EGL, headless on the CPU.

Drake's camera frame C: +z along the optical axis, +x right, +y down in the image.
Depth images hold the z coordinate of each pixel's point in C (m); inf (too far) and
0 (too near) carry no point. The numpy part of this module needs no simulator.
"""

import ctypes
import math
import typing

import numpy as np

from quadstep.errors import UsageError
from quadstep.perception import compiled

# The renderer's name in the SceneGraph.
RENDERER_NAME = "quadstep_vtk"
# Measured: RenderEngineVtk (Drake 1.51) renders pixel (u, v) along the ray through
# (u - cx + 1/2, v - cy + 1/2) for CameraInfo's principal point (cx, cy) = (w/2 - 1/2,
# h/2 - 1/2); with this offset a rendered floor comes back flat to 1e-6 m instead of
# tilted by half a pixel (1.5 mm at 1 m). tests/test_perception_systems.py checks it.
RENDERED_PRINCIPAL_POINT_OFFSET_PX = -0.5


def R_TC(pitch: float) -> np.ndarray:
    """Rotation from the trunk frame T (x forward, z up) to the camera frame C, pitched down.

    Unpitched, C's z is T's x, C's x is T's -y and C's y is T's -z; the pitch turns the
    optical axis down about T's y axis.
    """
    level = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    c, s = math.cos(pitch), math.sin(pitch)
    pitch_down = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return pitch_down @ level


def X_TC(config) -> np.ndarray:
    """The camera's pose in the trunk frame as a 4x4 matrix (config: CameraConfig)."""
    X = np.eye(4)
    X[:3, :3] = R_TC(config.pitch)
    X[:3, 3] = np.asarray(config.mount_xyz, dtype=float)
    return X


def intrinsics(width: int, height: int, fov_y: float) -> typing.Tuple[float, float, float, float]:
    """(fx, fy, cx, cy) in pixels as Drake's CameraInfo(width, height, fov_y) defines them."""
    fy = 0.5 * height / math.tan(0.5 * fov_y)
    return fy, fy, 0.5 * width - 0.5, 0.5 * height - 0.5


class DepthProjector:
    """Turns depth images of one camera on the trunk into world points (numpy).

    Everything that does not change between frames is computed once: each pixel's ray
    in the trunk frame T, and the depth interval over which that ray lies inside the
    self-filter box (the robot itself), so a frame costs a few vector operations.

    Args:
        config: a quadstep.scenario.CameraConfig.
        self_filter_box: [x_min, x_max, y_min, y_max, z_min, z_max] in the trunk frame:
            points inside are the robot itself and dropped (None: keep all).
        principal_point_offset_px: added to CameraInfo's principal point (see
            RENDERED_PRINCIPAL_POINT_OFFSET_PX; 0 for an ideal pinhole camera).
        decimation: None (use every pixel) or (points_per_cell, cell_m, floor_below_trunk_m):
            near the robot a cell catches dozens of pixels; keep every s-th pixel along
            both image axes, s chosen per pixel from its footprint on a level floor
            floor_below_trunk_m under a level trunk, so that about points_per_cell
            remain per cell (the far field keeps every pixel).
    """

    def __init__(self, config, self_filter_box=None,
                 principal_point_offset_px: float = RENDERED_PRINCIPAL_POINT_OFFSET_PX,
                 decimation=None):
        self.width, self.height = int(config.width), int(config.height)
        self.near_m, self.far_m = float(config.depth_range[0]), float(config.depth_range[1])
        self.noise_coefficient = float(config.depth_noise_coefficient)
        fx, fy, cx, cy = intrinsics(self.width, self.height, config.fov_y)
        cx += principal_point_offset_px
        cy += principal_point_offset_px
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        # Point in C per metre of depth, (height * width, 3).
        self._rays_C = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u, dtype=float)],
                                axis=-1).reshape(-1, 3)
        self._fx, self._fy, self._cx, self._cy = fx, fy, cx, cy
        X = X_TC(config)
        self.X_TC = X
        self.p_TC = X[:3, 3].copy()
        # (3, n) float32: a frame's arithmetic is memory-bound, and 1e-7 relative is plenty.
        self._rays_T = np.ascontiguousarray((self._rays_C @ X[:3, :3].T).T, dtype=np.float32)
        # Depth interval of each ray inside the self-filter box (slab method).
        n = self._rays_C.shape[0]
        self._self_in = np.full(n, np.inf)
        self._self_out = np.full(n, -np.inf)
        if self_filter_box is not None:
            d_in, d_out = np.zeros(n), np.full(n, np.inf)
            for k in range(3):
                lo, hi = self_filter_box[2 * k] - self.p_TC[k], self_filter_box[2 * k + 1] - self.p_TC[k]
                r = self._rays_T[k]
                with np.errstate(divide="ignore", invalid="ignore"):
                    a, b = lo / r, hi / r
                parallel = r == 0
                inside_slab = (lo <= 0) & (0 <= hi)
                a = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), a)
                b = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), b)
                d_in = np.maximum(d_in, np.minimum(a, b))
                d_out = np.minimum(d_out, np.maximum(a, b))
            hit = d_in <= d_out
            self._self_in[hit], self._self_out[hit] = d_in[hit], d_out[hit]
        self._used = np.ones(n, dtype=bool)
        if decimation is not None and decimation[0] > 0:
            points_per_cell, cell_m, floor_below_m = decimation
            r = self._rays_T
            with np.errstate(divide="ignore", invalid="ignore"):
                depth = (-floor_below_m - self.p_TC[2]) / r[2]
                ray_norm = np.sqrt(np.sum(np.square(r.astype(float)), axis=0))
                range_m = depth * ray_norm
                count = cell_m ** 2 * (np.abs(r[2]) / ray_norm) * fx * fy / np.square(range_m)
            count = np.where((depth > 0) & np.isfinite(count), count, 0.0)
            stride = np.maximum(1, np.floor(np.sqrt(count / points_per_cell))).astype(int)
            u_flat, v_flat = u.reshape(-1), v.reshape(-1)
            self._used = (u_flat % stride == 0) & (v_flat % stride == 0)

    def valid_depths(self, depth_m) -> typing.Tuple[np.ndarray, np.ndarray]:
        """(pixel indices, depths) of the pixels that carry a point (not the robot's own)."""
        depth = np.asarray(depth_m, dtype=np.float32).reshape(-1)
        if depth.size != self._rays_C.shape[0]:
            raise ValueError(f"depth image has {depth.size} pixels, expected "
                             f"{self.width} x {self.height}")
        # Compiled: (depth >= near) & (depth <= far) & used & ~inside the self filter.
        index = compiled.valid_pixels(depth, self._used, self._self_in, self._self_out,
                                      np.float32(self.near_m), np.float32(self.far_m))
        return index, depth[index]

    def depth_noise_std_m(self, depth_m: np.ndarray) -> np.ndarray:
        """The standard deviation of the depth noise at each depth (m)."""
        return self.noise_coefficient * np.square(depth_m)

    def _noisy_depths(self, depth_m, rng):
        index, depth = self.valid_depths(depth_m)
        std = self.depth_noise_std_m(depth)
        if rng is not None and self.noise_coefficient > 0 and depth.size:
            depth = depth + std * rng.standard_normal(depth.size)
        return index, depth, std

    def points_C(self, depth_m, rng: typing.Optional[np.random.Generator] = None):
        """Points in the camera frame (n, 3) and their depth noise std (n,).

        With rng and a nonzero noise coefficient, Gaussian noise of that std is added
        along the depth.
        """
        index, depth, std = self._noisy_depths(depth_m, rng)
        return self._rays_C[index] * depth[:, None], std

    def points_W(self, depth_m, X_WT: np.ndarray, rng: typing.Optional[np.random.Generator] = None):
        """World points (n, 3) and their depth noise std (n,) for a trunk at X_WT (4x4)."""
        index, depth, std = self._noisy_depths(depth_m, rng)
        R = X_WT[:3, :3].astype(np.float32)
        p = (X_WT[:3, :3] @ self.p_TC + X_WT[:3, 3]).astype(np.float32)
        if depth.dtype == np.float32:
            # Compiled, the same float32 arithmetic as below in one loop (noisy depths are
            # float64, and numpy's mixed arithmetic is kept for them).
            return compiled.world_points(self._rays_T, index, depth, R, p), std
        rays = self._rays_T[:, index]
        points = np.empty((depth.size, 3), dtype=np.float32)
        for k in range(3):
            points[:, k] = (R[k, 0] * rays[0] + R[k, 1] * rays[1] + R[k, 2] * rays[2]) * depth + p[k]
        return points, std


    def self_pixels(self, depth_m) -> np.ndarray:
        """(height * width,) bool: pixels that see the robot itself (or are too near)."""
        depth = np.asarray(depth_m, dtype=np.float32).reshape(-1)
        # Compiled: (depth < near) | ((depth >= self_in) & (depth <= self_out)).
        return compiled.self_pixels(depth, self._self_in, self._self_out, np.float32(self.near_m))

    def expected_points(self, p_W: np.ndarray, X_WT: np.ndarray, cell_area_m2: float,
                        blocked_pixels: typing.Optional[np.ndarray] = None) -> np.ndarray:
        """How many pixels would land on a level cell of area cell_area_m2 centred at each
        of the (n, 3) points p_W, for a trunk at X_WT; 0 outside the view or where the
        cell's centre falls on a blocked pixel (the robot itself).

        A pixel subtends 1/(fx fy) sr, so a level patch at range r seen at an angle of
        incidence i (from the vertical) catches area * cos(i) * fx * fy / r^2 pixels.
        """
        X_WC = X_WT @ self.X_TC
        d_W = p_W - X_WC[:3, 3]
        p_C = d_W @ X_WC[:3, :3]
        z = p_C[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self._fx * p_C[:, 0] / z + self._cx
            v = self._fy * p_C[:, 1] / z + self._cy
            r2 = np.einsum("ij,ij->i", d_W, d_W)
            count = cell_area_m2 * np.abs(d_W[:, 2]) / np.sqrt(r2) * self._fx * self._fy / r2
            visible = ((z >= self.near_m) & (z <= self.far_m) & (u >= -0.5) & (u <= self.width - 0.5)
                       & (v >= -0.5) & (v <= self.height - 0.5))
        if blocked_pixels is not None and visible.any():
            pixel = (np.clip(np.round(v[visible]), 0, self.height - 1).astype(np.intp) * self.width
                     + np.clip(np.round(u[visible]), 0, self.width - 1).astype(np.intp))
            visible[np.flatnonzero(visible)[blocked_pixels[pixel]]] = False
        return np.where(visible, count, 0.0)


def depth_to_points_W(projector: DepthProjector, depth_m, X_WT: np.ndarray,
                      point_noise_floor_m: float = 0.0,
                      rng: typing.Optional[np.random.Generator] = None):
    """World-frame points (n, 3) and their height variances (n,) from one depth image.

    Args:
        projector: the camera's DepthProjector (intrinsics, mount, self filter).
        depth_m: (height, width) depth image (m).
        X_WT: 4x4 pose of the trunk in the world; a non-finite pose gives no points.
        point_noise_floor_m: height std of a point when the depth noise is off (m).
        rng: draws the depth noise (None: no noise).
    """
    X_WT = np.asarray(X_WT, dtype=float)
    if not np.all(np.isfinite(X_WT)):
        return np.zeros((0, 3)), np.zeros(0)
    points, std = projector.points_W(depth_m, X_WT, rng)
    return points, np.square(std, dtype=float) + point_noise_floor_m ** 2


def _check_egl():
    """Raises a UsageError naming the missing system libraries when EGL cannot load."""
    for library, package in (("libEGL.so.1", "libegl1"), ("libEGL_mesa.so.0", "libegl-mesa0")):
        try:
            ctypes.CDLL(library)
        except OSError:
            raise UsageError(
                f"the depth camera renders headless through EGL, but {library} cannot be "
                f"loaded: install Debian's {package} (apt-get install libegl1 libegl-mesa0)"
            ) from None


def AddDepthCamera(builder, scene_graph, plant, body_name: str, config,
                   model_instance=None):
    """Adds the renderer (once) and an RgbdSensor fixed to `body_name`; returns the sensor.

    The sensor's "depth_image_32f" output port carries the depth image (m).

    Args:
        builder: the DiagramBuilder holding plant and scene_graph.
        scene_graph: the SceneGraph the plant registers its geometry with.
        plant: the MultibodyPlant (finalized).
        body_name: the body that carries the camera (Aliengo: "trunk").
        config: a quadstep.scenario.CameraConfig.
        model_instance: the robot's model instance (None: the unique body of that name).
    """
    from pydrake.geometry import (ClippingRange, ColorRenderCamera, DepthRange,
                                  DepthRenderCamera, MakeRenderEngineVtk, RenderCameraCore,
                                  RenderEngineVtkParams)
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.systems.sensors import CameraInfo, RgbdSensor

    _check_egl()
    if not scene_graph.HasRenderer(RENDERER_NAME):
        scene_graph.AddRenderer(RENDERER_NAME, MakeRenderEngineVtk(RenderEngineVtkParams()))
    body = (plant.GetBodyByName(body_name) if model_instance is None
            else plant.GetBodyByName(body_name, model_instance))
    near_m, far_m = float(config.depth_range[0]), float(config.depth_range[1])
    core = RenderCameraCore(
        RENDERER_NAME, CameraInfo(int(config.width), int(config.height), float(config.fov_y)),
        ClippingRange(0.5 * near_m, 2.0 * far_m), RigidTransform())
    depth_camera = DepthRenderCamera(core, DepthRange(near_m, far_m))
    color_camera = ColorRenderCamera(core, False)
    X = X_TC(config)
    X_PB = RigidTransform(RotationMatrix(X[:3, :3]), X[:3, 3])
    sensor = builder.AddSystem(RgbdSensor(
        parent_id=plant.GetBodyFrameIdOrThrow(body.index()), X_PB=X_PB,
        color_camera=color_camera, depth_camera=depth_camera))
    sensor.set_name("depth_camera")
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor
