"""The depth camera as a pinhole model, its OpenGL matrices, and what a PrimeSense delivers.

The simulated arm renders RGB-D frames with pybullet's CPU renderer. This module
is the geometry between that renderer and the rest of groundling, and nothing
else: it never imports pybullet, so perception and tests can use the same model
on recorded frames.

Conventions, written down once:

* Camera frames are ROS optical frames (REP-103/104): x right, y down, z forward.
  A pose ``T_base_camera`` is the 4x4 row-major transform taking points in the
  optical frame to the robot base frame.
* Pixels follow OpenCV: ``u`` to the right, ``v`` down, and integer coordinates
  are pixel *centres*, so the image spans ``[-0.5, width - 0.5]``. A centred
  principal point is therefore ``cx = (width - 1) / 2``.
* Depth images hold z-depth along the optical axis in metres, float32, NaN where
  there is no measurement (REP-118). ``linear_depth`` gives +inf where the
  renderer hit nothing; the sensor model turns that into NaN.

What it holds:

* :class:`Intrinsics`: the pinhole camera (``K``, from a field of view, rescaled).
* :func:`opengl_projection`, :func:`opengl_view`: the column-major matrices that
  make pybullet's ``getCameraImage`` render exactly that pinhole camera at that pose.
* :func:`linear_depth`: pybullet's nonlinear [0, 1] depth buffer to metres.
* :class:`PrimeSenseModel`: range limits, disparity quantisation, axial noise and
  missing data at edges, as a Kinect v1 / PrimeSense Carmine would produce them.
* :class:`Intrinsics`, :func:`back_project`, :func:`project` come from
  :mod:`groundling.camera` (the learner uses the same geometry) and are
  re-exported here.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from groundling.camera import Intrinsics, back_project, inverse_rigid, project

__all__ = ["Intrinsics", "PrimeSenseModel", "back_project", "linear_depth", "opengl_projection", "opengl_view", "project"]

# OpenGL's camera looks down -z with y up; the optical frame looks down +z with
# y down. The two share x, so one is the other turned half a turn about x (a
# matrix that is its own inverse).
_GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])

# Depth-buffer values this close to 1 are the cleared buffer (nothing hit),
# about 17 float32 steps below 1.
_FAR_PLANE_TOLERANCE = 1e-6


def _column_major(matrix: np.ndarray) -> list[float]:
    """16 floats in the order OpenGL (and pybullet) read a 4x4 matrix."""
    return [float(x) for x in np.asarray(matrix, dtype=float).T.reshape(16)]


# Where pybullet's CPU renderer (TinyRenderer) samples pixel (u, v), relative to
# the pixel centre that standard OpenGL rasterisation would sample, in pixels
# (u right, v down). TinyRenderer evaluates triangles at integer window
# coordinates and flips rows on copy-out, so it samples half a pixel left of
# and half a pixel below the centre. Measured by rendering tilted planes and
# fitting the offset that makes back-projected points coplanar: (-0.5, +0.5)
# leaves 0.3 um rms, any other half-pixel choice millimetres (pybullet 3.2.x).
TINY_RENDERER_SAMPLE_OFFSET_PX = (-0.5, 0.5)


def opengl_projection(intr: Intrinsics, near: float, far: float, *, sample_offset_px: tuple[float, float] = TINY_RENDERER_SAMPLE_OFFSET_PX) -> list[float]:
    """The projection matrix that renders the pinhole camera ``intr``, column-major for ``getCameraImage``.

    Pixel ``(u, v)`` of the rendered image then shows exactly the ray of the
    pinhole model through ``(u, v)``, off-centre principal point included
    (``computeProjectionMatrixFOV`` cannot express one, and is half a pixel
    off besides). Standard OpenGL samples pixel ``u`` at normalised device x
    ``2(u + 0.5)/W - 1``; pybullet's image row 0 is the top (NDC y = +1), so
    ``v`` runs against NDC y. A renderer that samples ``sample_offset_px``
    away from the centre (see ``TINY_RENDERER_SAMPLE_OFFSET_PX``, the default
    because the simulated arm uses the CPU renderer; pass ``(0.0, 0.0)`` for a
    renderer that samples centres) is compensated by moving the principal
    point by the same amount. Writing ``u = fx x/z + cx``, ``v = fy y/z + cy``
    in OpenGL eye coordinates (x, -y, -z) gives the matrix below; the depth
    rows are OpenGL's usual ones, which :func:`linear_depth` inverts.
    """
    if not 0.0 < near < far:
        raise ValueError(f"need 0 < near < far, got near={near}, far={far}")
    w, h = intr.width, intr.height
    ou, ov = sample_offset_px
    projection = np.array(
        [
            [2.0 * intr.fx / w, 0.0, 1.0 - 2.0 * (intr.cx + 0.5 + ou) / w, 0.0],
            [0.0, 2.0 * intr.fy / h, 2.0 * (intr.cy + 0.5 + ov) / h - 1.0, 0.0],
            [0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )
    return _column_major(projection)


def opengl_view(T_base_camera: np.ndarray) -> list[float]:
    """The view matrix for a camera whose optical frame sits at ``T_base_camera``, column-major for ``getCameraImage``.

    OpenGL wants base-to-eye with the eye looking down -z, y up; that is the
    inverse of the pose, followed by the half turn about x from optical to OpenGL axes.
    """
    return _column_major(_GL_FROM_OPTICAL @ inverse_rigid(T_base_camera))


def linear_depth(depth_buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metres of z-depth along the optical axis from pybullet's nonlinear [0, 1] depth buffer.

    The buffer holds window depth ``(z_ndc + 1) / 2`` of the projection from
    :func:`opengl_projection`; inverting it gives ``z = far near / (far - (far - near) d)``.
    Pixels where the renderer hit nothing hold the far plane's value, 1 to
    within float32 rounding (pybullet gives 1 - 6e-8 with an explicit matrix);
    anything within ``_FAR_PLANE_TOLERANCE`` of 1 comes back as +inf, not as a
    surface at the far plane, so that a far plane closer than the sensor's
    range cannot invent a wall. A real surface that close to 1 lies within
    ``1e-6 * far / near`` (relative) of the far plane.
    """
    d = np.asarray(depth_buffer, dtype=np.float64)
    with np.errstate(divide="ignore"):
        z = far * near / (far - (far - near) * d)
    z[d >= 1.0 - _FAR_PLANE_TOLERANCE] = np.inf
    return z.astype(np.float32)


@dataclasses.dataclass(frozen=True)
class PrimeSenseModel:
    """What a PrimeSense (Kinect v1, Xtion, Carmine 1.08) makes of a true depth image.

    The sensor triangulates a projected IR speckle pattern: it measures
    disparity ``d = f b / z`` in the IR camera with ``subpixel`` resolution, and
    z follows from it. Every effect below is applied in disparity, where it
    physically happens, and so has the right growth with range:

    * **Quantisation.** Disparity comes in steps of 1/8 pixel (the 11-bit raw
      value; Khoshelham & Elberink 2012, Konolige & Mihelich "Technical
      description of Kinect calibration"), so depth comes in steps of
      ``z^2 / (8 f b)``: 2.9 mm at 1 m, 26 mm at 3 m. The step belongs to the
      sensor's native ``sensor_width_px`` = 640 IR image: ``focal_px`` is the
      intrinsics' fx rescaled to that width, so a driver that renders at
      320 x 240 for speed does not get a coarser depth grid than the real device.
    * **Axial noise.** Khoshelham & Elberink (2012, Sensors 12(2):1437,
      "Accuracy and resolution of Kinect depth data for indoor mapping
      applications") model the random error as ``sigma_z = z^2 sigma_d / (f b)``,
      a constant disparity error, growing from millimetres to about 4 cm at
      5 m; we use ``sigma_z = k z^2`` with ``k = 1.425e-3 / m``. That ``k`` is the
      *total* random error a user measures on a plane, quantisation included,
      so the Gaussian disparity noise added before quantisation is the part not
      already explained by the step (``sigma_d^2 = (k f b)^2 - step^2 / 12``);
      the delivered error then has standard deviation ``k z^2``, not more.
    * **Range.** Nothing closer than ``min_range_m`` (0.5 m: closer, the
      pattern is out of focus and saturates; data sheets quote 0.8 m, but the
      OpenNI drivers return readings from about 0.5 m) or beyond
      ``max_range_m`` (5 m, where the pattern is too faint); both, and everything where
      the renderer hit nothing, are NaN. The gate is on the measured value, as
      the device applies it.
    * **Depth edges.** The block-matching window (reportedly about 9 x 9
      pixels) straddles both sides of a discontinuity and matches neither
      well, so a pixel whose 4-neighbour differs
      by more than ``edge_jump_rel`` times its depth is missing. 3 % of z is
      well above the neighbour-to-neighbour change of any surface the sensor
      would still measure (at f = 577 px it needs a slope beyond 86 deg) and
      below the step of a 3 cm object on a table at 1 m, which a real device
      does lose along its outline. Within ``edge_band_px`` of such an edge a
      further ``edge_dropout`` fraction of pixels is missing at random: the
      ragged border real depth images show.
    * **Projector shadow.** The IR projector sits ``baseline_m`` to the
      camera's right (+x in the optical frame: on the device's right when it
      looks out; the emitter is on the left as you face a Kinect), so surfaces
      the camera sees but the projector cannot light get no pattern: the band
      of missing depth to the left of every foreground object. A pixel is in
      shadow when its projector column ``u - f b / z`` lies beyond one already
      claimed by a pixel to its right on the same row. ``projector_shadow=False``
      turns it off.

    Not modelled: lateral noise and the blob-shaped smoothing of the correlation
    window, IR absorption and specular dropouts, temporal noise correlation.
    """

    min_range_m: float = 0.5
    max_range_m: float = 5.0
    baseline_m: float = 0.075
    subpixel: float = 1.0 / 8.0
    k_axial_per_m: float = 1.425e-3
    sensor_width_px: int = 640
    edge_jump_rel: float = 0.03
    edge_band_px: int = 2
    edge_dropout: float = 0.2
    projector_shadow: bool = True

    def focal_px(self, intr: Intrinsics) -> float:
        """The IR camera's focal length at the sensor's native width, the focal length its disparity is measured in."""
        return intr.fx * self.sensor_width_px / intr.width

    def depth_step_m(self, z: np.ndarray | float, intr: Intrinsics) -> np.ndarray | float:
        """The depth quantisation step at depth ``z``: one disparity step, ``z^2 subpixel / (f b)``."""
        return np.square(z) * self.subpixel / (self.focal_px(intr) * self.baseline_m)

    def sigma_m(self, z: np.ndarray | float) -> np.ndarray | float:
        """The axial standard deviation of a measurement at depth ``z`` (Khoshelham & Elberink 2012)."""
        return self.k_axial_per_m * np.square(z)

    def apply(self, depth_true: np.ndarray, intr: Intrinsics, rng: np.random.Generator) -> np.ndarray:
        """The depth image the sensor would deliver for ``depth_true`` (metres, inf or NaN where nothing is there).

        Returns float32 metres with NaN where the sensor gives no measurement.
        The random draws have a fixed order and shape, whatever the scene, so a
        seeded ``rng`` reproduces a frame exactly.
        """
        z = np.asarray(depth_true, dtype=np.float64)
        if z.shape != (intr.height, intr.width):
            raise ValueError(f"depth image is {z.shape}, intrinsics say {(intr.height, intr.width)}")
        fb = self.focal_px(intr) * self.baseline_m
        noise = rng.standard_normal(z.shape)
        dropout = rng.random(z.shape)

        surface = np.isfinite(z) & (z > 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            disparity = np.where(surface, fb / z, 0.0)
        missing = ~surface | _depth_edges(z, self.edge_jump_rel)
        near_edge = _dilate(missing & surface, self.edge_band_px)
        missing |= near_edge & (dropout < self.edge_dropout)
        if self.projector_shadow:
            missing |= _projector_shadow(disparity, surface, self.focal_px(intr) / intr.fx)

        step = self.subpixel
        sigma_total = self.k_axial_per_m * fb
        sigma_added = math.sqrt(max(sigma_total**2 - step**2 / 12.0, 0.0))
        measured = np.round((disparity + sigma_added * noise) / step) * step
        with np.errstate(divide="ignore"):
            out = fb / measured
        missing |= (measured <= 0.0) | (out < self.min_range_m) | (out > self.max_range_m)
        out[missing] = np.nan
        return out.astype(np.float32)


def _depth_edges(z: np.ndarray, jump_rel: float) -> np.ndarray:
    """Pixels with a 4-neighbour more than ``jump_rel`` times the nearer depth away (no surface next door counts as a jump)."""
    edges = np.zeros(z.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        for a, b in ((z[:-1, :], z[1:, :]), (z[:, :-1], z[:, 1:])):
            jump = np.abs(a - b)
            big = np.where(np.isnan(jump), True, jump > jump_rel * np.minimum(a, b))
            if a.shape[0] < z.shape[0]:
                edges[:-1, :] |= big
                edges[1:, :] |= big
            else:
                edges[:, :-1] |= big
                edges[:, 1:] |= big
    return edges


def _dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """Grow a boolean mask by a (2r+1)-square, separably, with shifted ORs (no SciPy needed)."""
    out = mask.copy()
    for axis in (0, 1):
        grown = out.copy()
        n = out.shape[axis]
        for shift in range(1, min(radius, n - 1) + 1):
            src_lo = [slice(None)] * 2
            dst_lo = [slice(None)] * 2
            src_lo[axis], dst_lo[axis] = slice(shift, None), slice(0, n - shift)
            grown[tuple(dst_lo)] |= out[tuple(src_lo)]
            grown[tuple(src_lo)] |= out[tuple(dst_lo)]
        out = grown
    return out


def _projector_shadow(disparity: np.ndarray, surface: np.ndarray, native_per_px: float) -> np.ndarray:
    """Pixels the projector, ``baseline`` to the camera's right, cannot light.

    On a rectified row the projector sees a surface point at column
    ``u_p = u - d(u)`` (in native pixels). Walking the row from the right, the
    projector's view is a running minimum of ``u_p``; a pixel whose ``u_p`` lies
    beyond that minimum is hidden behind something further right. A 0.5 px
    tolerance keeps sampling jitter on smooth slopes from counting as shadow.
    """
    width = disparity.shape[1]
    columns = np.arange(width, dtype=np.float64) * native_per_px
    u_p = np.where(surface, columns[None, :] - disparity, np.inf)
    from_right = np.minimum.accumulate(u_p[:, ::-1], axis=1)[:, ::-1]
    seen_to_right = np.full(u_p.shape, np.inf)
    seen_to_right[:, :-1] = from_right[:, 1:]
    return surface & (u_p > seen_to_right + 0.5)
