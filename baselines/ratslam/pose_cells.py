"""RatSLAM's pose cells: a wrapping 3-D (x, y, theta) continuous attractor network.

The network is an array ``P`` of shape ``(pc_dim_xy, pc_dim_xy, pc_dim_th)`` of non-negative
activities summing to one; each axis wraps. One update, in OpenRatSLAM's order
(``PosecellNetwork::on_odo``, Ball et al. 2013, section 4.2):

1. local excitation: ``P <- P * W_e`` (a ``pc_w_e_dim``-cube Gaussian, normalised to sum 1);
2. local inhibition: ``P <- P - P * W_i`` (a ``pc_w_i_dim``-cube Gaussian, normalised);
3. global inhibition: ``P <- max(P - pc_global_inhib, 0)``;
4. normalisation: ``P <- P / sum(P)``;
5. path integration: every heading layer ``k`` is shifted in (x, y) by the step's translation
   turned to that layer's heading, ``(dx cos phi_k - dy sin phi_k, dx sin phi_k + dy cos phi_k) /
   pc_cell_x_size`` cells, then the whole network is shifted along theta by ``dtheta /
   (2 pi / pc_dim_th)`` cells. Fractional shifts interpolate between the two neighbouring whole
   shifts (bilinear in x and y, linear in theta), which is what OpenRatSLAM's four quadrant
   weights compute for shifts under one cell; here any shift works. OpenRatSLAM moves along the
   heading only (``vtrans``); the lateral ``dy`` term is zero for such odometry;
6. the peak (``find_best``): the most active cell, then the population-vector (circular) mean of
   the axis sums over the ``2 pc_cells_to_avg + 1`` cube around it.

The Gaussians are ``exp(-d^2 / (2 var^2))`` of the cell offset ``d``, as OpenRatSLAM's
``norm2d`` builds them: its ``pc_w_e_var`` and ``pc_w_i_var`` act as standard deviations in cells.
The 3-D kernels are separable, so each convolution is three 1-D wrapped convolutions
(``scipy.ndimage.convolve1d``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import ndimage

from ratslam2.core.config import check_integer, check_positive

__all__ = ["PoseCellConfig", "PoseCells", "gaussian_kernel", "attractor_update", "shift_xy",
           "shift_theta", "find_peak", "pc_distance"]

_OWNER = "ratslam.pose_cells"


@dataclass(frozen=True)
class PoseCellConfig:
    """The pose-cell network and the view cells' energy injection into it.

    Parameters
    ----------
    pc_dim_xy, pc_dim_th : int
        Cells along x and y, and along theta (OpenRatSLAM defaults 21 and 36).
    pc_w_e_dim, pc_w_i_dim : int
        Side of the excitation and inhibition kernels in cells, odd (defaults 7 and 5).
    pc_w_e_var, pc_w_i_var : float
        Width of the excitation and inhibition Gaussians in cells (defaults 1 and 2; a standard
        deviation, as OpenRatSLAM uses them).
    pc_global_inhib : float
        Activity subtracted from every cell each update (default 0.00002).
    pc_cell_x_size : float
        Side of a cell in metres. Scaled: OpenRatSLAM's default is 1 m for road-scale datasets;
        0.25 m here, so the 21-cell network wraps every 5.25 m in our 8-20 m arenas and a step
        (0.125 m at 0.5 m/s and 4 Hz) moves the packet half a cell.
    pc_cells_to_avg : int
        Half-width (cells) of the cube around the peak cell that the peak is averaged over
        (OpenRatSLAM's hard-coded 3).
    pc_vt_inject_energy : float
        Energy a matched view template injects at its pose cell (default 0.15), scaled by
        ``(30 - exp(1.2 decay)) / 30`` as OpenRatSLAM does.
    vt_active_decay : float
        Decay added to a template each step it stays the active one, and its floor (default 1).
    pc_vt_restore : float
        Decay every template recovers per view (default 0.05).
    vt_recent : int
        A template among the ``vt_recent`` newest injects nothing (OpenRatSLAM's hard-coded 10).
    """

    pc_dim_xy: int = 21  # cells; OpenRatSLAM default
    pc_dim_th: int = 36  # cells; OpenRatSLAM default
    pc_w_e_dim: int = 7  # cells; OpenRatSLAM default
    pc_w_i_dim: int = 5  # cells; OpenRatSLAM default
    pc_w_e_var: float = 1.0  # cells; OpenRatSLAM default
    pc_w_i_var: float = 2.0  # cells; OpenRatSLAM default
    pc_global_inhib: float = 0.00002  # activity; OpenRatSLAM default
    pc_cell_x_size: float = 0.25  # m; scaled (see above)
    pc_cells_to_avg: int = 3  # cells; OpenRatSLAM constant
    pc_vt_inject_energy: float = 0.15  # activity; OpenRatSLAM default
    vt_active_decay: float = 1.0  # OpenRatSLAM default
    pc_vt_restore: float = 0.05  # per view; OpenRatSLAM default
    vt_recent: int = 10  # templates; OpenRatSLAM constant

    def __post_init__(self) -> None:
        check_integer(_OWNER, "pc_dim_xy", self.pc_dim_xy, minimum=3, unit="cells")
        check_integer(_OWNER, "pc_dim_th", self.pc_dim_th, minimum=3, unit="cells")
        for name, most in (("pc_w_e_dim", self.pc_dim_xy), ("pc_w_i_dim", self.pc_dim_xy)):
            value = getattr(self, name)
            check_integer(_OWNER, name, value, minimum=1, maximum=min(most, self.pc_dim_th), unit="cells")
            if value % 2 == 0:
                raise ValueError(f"{_OWNER}.{name} must be odd (cells), got {value!r}")
        for name in ("pc_w_e_var", "pc_w_i_var", "pc_cell_x_size", "vt_active_decay"):
            check_positive(_OWNER, name, getattr(self, name))
        for name in ("pc_global_inhib", "pc_vt_inject_energy", "pc_vt_restore"):
            check_positive(_OWNER, name, getattr(self, name), allow_zero=True)
        check_integer(_OWNER, "pc_cells_to_avg", self.pc_cells_to_avg, minimum=0,
                      maximum=(min(self.pc_dim_xy, self.pc_dim_th) - 1) // 2, unit="cells")
        check_integer(_OWNER, "vt_recent", self.vt_recent, minimum=0, unit="templates")

    @property
    def th_size(self) -> float:
        """Angle of one heading cell (rad)."""
        return 2.0 * math.pi / self.pc_dim_th


def gaussian_kernel(dim: int, var: float) -> np.ndarray:
    """1-D kernel ``exp(-(i - c)^2 / (2 var^2))`` over ``dim`` cells centred on ``c``, summing to 1.

    The outer product of three such kernels is OpenRatSLAM's normalised 3-D ``norm2d`` cube.
    """
    d = np.arange(dim) - dim // 2
    w = np.exp(-(d * d) / (2.0 * var * var))
    return w / w.sum()


def _convolve(activity: np.ndarray, kernel: np.ndarray, kernel_th: np.ndarray) -> np.ndarray:
    out = ndimage.convolve1d(activity, kernel, axis=0, mode="wrap")
    out = ndimage.convolve1d(out, kernel, axis=1, mode="wrap")
    return ndimage.convolve1d(out, kernel_th, axis=2, mode="wrap")


def attractor_update(activity: np.ndarray, w_e: np.ndarray, w_i: np.ndarray,
                     global_inhib: float) -> np.ndarray:
    """Steps 1-4 of the update: excite, inhibit locally and globally, normalise.

    ``w_e`` and ``w_i`` are the 1-D kernels (:func:`gaussian_kernel`), applied along all three
    axes with wrap. If every cell is inhibited to zero (a flat network), the excited activity,
    normalised, is returned instead.
    """
    excited = _convolve(activity, w_e, w_e)
    inhibited = excited - _convolve(excited, w_i, w_i)
    out = np.maximum(inhibited - global_inhib, 0.0)
    total = float(out.sum())
    if not total > 0:
        return excited / float(excited.sum())
    return out / total


@lru_cache(maxsize=256)
def _layer_gather(shape: tuple[int, int, int], fx: bytes, fy: bytes) -> np.ndarray:
    """Flat indices that move heading layer ``k`` by whole shifts ``(fx[k], fy[k])`` (int64
    bytes) with wrap: ``activity.ravel()[index]`` is the moved network (read-only)."""
    nx, ny, nth = shape
    sx, sy = np.frombuffer(fx, dtype=np.int64), np.frombuffer(fy, dtype=np.int64)
    ix = (np.arange(nx)[:, None] - sx[None, :]) % nx  # (nx, nth): source of x
    iy = (np.arange(ny)[:, None] - sy[None, :]) % ny
    flat = (ix[:, None, :] * ny + iy[None, :, :]) * nth + np.arange(nth)[None, None, :]
    flat.flags.writeable = False
    return flat


def _roll_one(a: np.ndarray, axis: int) -> np.ndarray:
    """``np.roll(a, 1, axis)`` of a 3-D array, by two slice copies."""
    out = np.empty_like(a)
    src, dst = [slice(None)] * 3, [slice(None)] * 3
    src[axis], dst[axis] = slice(None, -1), slice(1, None)
    out[tuple(dst)] = a[tuple(src)]
    src[axis], dst[axis] = slice(-1, None), slice(None, 1)
    out[tuple(dst)] = a[tuple(src)]
    return out


def shift_xy(activity: np.ndarray, sx: np.ndarray, sy: np.ndarray) -> np.ndarray:
    """Shift heading layer ``k`` of ``activity`` (shape ``(nx, ny, nth)``) by ``(sx[k], sy[k])``
    cells with wrap; a fractional shift interpolates bilinearly between whole shifts.

    Mass is conserved and the centre of mass of each layer moves by exactly its shift. The
    gather of each set of whole shifts is built once (they repeat from step to step).
    """
    fx, fy = np.floor(sx), np.floor(sy)
    ax, ay = sx - fx, sy - fy
    flat = _layer_gather(activity.shape, fx.astype(np.int64).tobytes(), fy.astype(np.int64).tobytes())
    whole = np.take(activity.ravel(), flat)  # each layer moved by its whole shift
    # one cell further along x, along y, along both: the same layers rolled by one cell
    on_x = _roll_one(whole, 0)
    out = (1 - ax) * (1 - ay) * whole
    out += ax * (1 - ay) * on_x
    out += (1 - ax) * ay * _roll_one(whole, 1)
    out += ax * ay * _roll_one(on_x, 1)
    return out


def shift_theta(activity: np.ndarray, s: float) -> np.ndarray:
    """Shift the whole network by ``s`` heading cells with wrap, linearly interpolated."""
    f = math.floor(s)
    a = s - f
    out = np.roll(activity, f, axis=2)
    if a > 0:
        out = (1 - a) * out + a * np.roll(activity, f + 1, axis=2)
    return out


def find_peak(activity: np.ndarray, half: int) -> np.ndarray:
    """The packet's centre ``(x, y, th)`` in cells, each in ``[0, dim)``.

    The most active cell, then, on each axis, the circular mean of the activity summed over the
    ``(2 half + 1)``-cube around it (OpenRatSLAM's ``find_best``).
    """
    dims = activity.shape
    best = np.unravel_index(int(np.argmax(activity)), dims)
    offsets = np.arange(-half, half + 1)
    idx = [(b + offsets) % n for b, n in zip(best, dims)]
    cube = activity[np.ix_(*idx)]
    out = np.empty(3)
    for axis, (cells, n) in enumerate(zip(idx, dims)):
        w = cube.sum(axis=tuple(a for a in range(3) if a != axis))
        ang = 2.0 * math.pi * cells / n
        out[axis] = (math.atan2(float(w @ np.sin(ang)), float(w @ np.cos(ang))) * n / (2.0 * math.pi)) % n
    return out


def pc_distance(a, b, dim_xy: int, dim_th: int) -> np.ndarray:
    """Euclidean distance in cells between pose-cell positions ``a`` and ``b`` (``(..., 3)``),
    each axis wrapped (OpenRatSLAM's ``get_delta_pc``)."""
    d = np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    n = np.array([dim_xy, dim_xy, dim_th], dtype=float)
    d = np.minimum(d % n, n - d % n)
    return np.sqrt((d * d).sum(axis=-1))


class PoseCells:
    """The network's state for one run: activity, the heading of each layer, the peak.

    Parameters
    ----------
    config : PoseCellConfig
    heading : float
        World heading (rad) of the start; the start cell ``(dim_xy // 2, dim_xy // 2, dim_th // 2)``
        holds all the activity and its layer points along ``heading``.
    """

    def __init__(self, config: PoseCellConfig, heading: float = 0.0) -> None:
        c = config
        self.config = c
        self.activity = np.zeros((c.pc_dim_xy, c.pc_dim_xy, c.pc_dim_th))
        start = (c.pc_dim_xy // 2, c.pc_dim_xy // 2, c.pc_dim_th // 2)
        self.activity[start] = 1.0
        self.layer_heading = heading + (np.arange(c.pc_dim_th) - start[2]) * c.th_size
        self._w_e = gaussian_kernel(c.pc_w_e_dim, c.pc_w_e_var)
        self._w_i = gaussian_kernel(c.pc_w_i_dim, c.pc_w_i_var)
        self.peak = np.array(start, dtype=float)

    def update(self, dx: float, dy: float, dtheta: float) -> np.ndarray:
        """One update (steps 1-6 above) for the robot-frame motion ``(dx, dy, dtheta)`` (m, rad);
        returns the new peak (cells)."""
        c = self.config
        a = attractor_update(self.activity, self._w_e, self._w_i, c.pc_global_inhib)
        self.activity = self.integrate(a, dx, dy, dtheta)
        self.peak = find_peak(self.activity, c.pc_cells_to_avg)
        return self.peak

    def integrate(self, activity: np.ndarray, dx: float, dy: float, dtheta: float) -> np.ndarray:
        """Path integration (step 5) of ``activity`` by ``(dx, dy, dtheta)``."""
        cos, sin = np.cos(self.layer_heading), np.sin(self.layer_heading)
        size = self.config.pc_cell_x_size
        out = shift_xy(activity, (dx * cos - dy * sin) / size, (dx * sin + dy * cos) / size)
        return shift_theta(out, dtheta / self.config.th_size) if dtheta != 0 else out

    def inject(self, cell, energy: float) -> None:
        """Add ``energy`` to the cell nearest ``cell`` (cells, wrapped)."""
        dims = self.activity.shape
        i, j, k = (int(round(float(v))) % n for v, n in zip(cell, dims))
        self.activity[i, j, k] += energy
