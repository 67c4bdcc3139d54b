"""Host-side read-outs of the air (called between steps, on a schedule): diagnostics, fields, CFL bound."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import xarray as xr

from hpcevap.air import kernels as K
from hpcevap.air.grid import AIR, LIQUID, SOLID
from hpcevap.thermo import saturation_vapor_density


def _face_speed_sum(u: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per cell, sum of |face velocity| over its six faces: nu h / dt of the sub-step bound (advection.py)."""
    su = np.abs(u[:-1]) + np.abs(u[1:])
    sv = np.abs(v[:, :-1]) + np.abs(v[:, 1:])
    sw = np.abs(w[:, :, :-1]) + np.abs(w[:, :, 1:])
    return su + sv + sw


def _cell_speed_sum(u: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per cell, sum over axes of the larger |face velocity| of its two faces: the 3-D donor-cell CFL."""
    su = np.maximum(np.abs(u[:-1]), np.abs(u[1:]))
    sv = np.maximum(np.abs(v[:, :-1]), np.abs(v[:, 1:]))
    sw = np.maximum(np.abs(w[:, :, :-1]), np.abs(w[:, :, 1:]))
    return su + sv + sw


class AirDiagnosticsMixin:
    """Mixed into AirSystem; reads its arrays only."""

    # vapor_mass, boundary_water_inflow and mean_air_temperature, which diagnostics() also returns, have
    # their metadata in output.variables.BUDGET_VARIABLES
    variables: ClassVar[dict[str, dict[str, str]]] = {
        "max_air_speed": {
            "units": "m s-1",
            "long_name": "largest cell-centred air speed",
            "standard_name": "wind_speed",
        },
        "cfl_number": {"units": "1", "long_name": "max over cells of dt sum_axes |u| / h (donor-cell CFL)"},
        "relative_humidity_mean": {
            "units": "1",
            "long_name": "mean relative humidity of air cells",
            "standard_name": "relative_humidity",
        },
        "relative_humidity_max": {"units": "1", "long_name": "largest relative humidity of an air cell"},
        "pcg_iterations": {"units": "1", "long_name": "pressure PCG iterations of the last step"},
        "pcg_residual": {"units": "1", "long_name": "pressure PCG final ||r|| / ||b|| of the last step"},
        "diffusion_iterations": {
            "units": "1",
            "long_name": "PCG iterations of the last diffusion solve (0: forward Euler, no solve)",
        },
        "max_divergence": {
            "units": "1",
            "long_name": "max over air cells of |div u| dt after projection (volume fraction "
            "created or destroyed per step)",
        },
        "advection_substeps": {"units": "1", "long_name": "scalar advection sub-steps of the last step"},
        "advection_courant": {
            "units": "1",
            "long_name": "max over cells of dt sum_6_faces |u| / h of the last step (before sub-stepping)",
        },
        "advection_time_fraction": {
            "units": "1",
            "long_name": "fraction of the last dt the scalars were advected over (< 1 past max sub-steps)",
        },
        "air_time_lag": {
            "units": "s",
            "long_name": "coupled time the air has not yet advanced by (air.update_dt_s; 0 without)",
        },
    }

    def _host(self: Any) -> dict[str, np.ndarray]:
        return {
            "flag": self.cell_flag.numpy(),
            "vapor": self.cell_vapor.numpy(),
            "T": self.cell_temperature.numpy().astype(np.float64),
            "u": self.face_u.numpy(),
            "v": self.face_v.numpy(),
            "w": self.face_w.numpy(),
        }

    def _relative_humidity(self: Any, a: dict[str, np.ndarray]) -> np.ndarray:
        rho_v = a["vapor"] / self.cell_volume
        return rho_v / saturation_vapor_density(a["T"], self.formula)

    def max_divergence(self: Any) -> float:
        """max |div u| dt over air cells with the current faces (dimensionless)."""
        self.launcher.launch(
            "air.diagnostics",
            K.divergence_times_dt,
            self.shape,
            [*self.faces, self.cell_flag, self.last_dt / self.cell_size, self.scratch],
        )
        return float(self.scratch.numpy().max())

    def diagnostics(self: Any) -> dict[str, float]:
        a = self._host()
        air = a["flag"] == AIR
        centred = np.stack(
            [
                0.5 * (a["u"][:-1] + a["u"][1:]),
                0.5 * (a["v"][:, :-1] + a["v"][:, 1:]),
                0.5 * (a["w"][:, :, :-1] + a["w"][:, :, 1:]),
            ],
            axis=-1,
        )
        speed = np.linalg.norm(centred, axis=-1)
        rh = self._relative_humidity(a)
        it, res = self.pressure_solver.last()
        dit = self.advection.diffusion_iterations(self.last_dt)
        nsub, courant, fraction = self.advection.last()
        any_air = bool(air.any())
        return {
            "boundary_water_inflow": self.inflow_total(),
            "mean_air_temperature": float(a["T"][air].mean()) if any_air else float("nan"),
            "max_air_speed": float(speed[air].max()) if any_air else 0.0,
            "cfl_number": float(
                _cell_speed_sum(a["u"], a["v"], a["w"]).max() * self.last_dt / self.cell_size
            ),
            "relative_humidity_mean": float(rh[air].mean()) if any_air else float("nan"),
            "relative_humidity_max": float(rh[air].max()) if any_air else float("nan"),
            "pcg_iterations": float(it),
            "pcg_residual": res,
            "diffusion_iterations": float(dit),
            "max_divergence": self.max_divergence(),
            "vapor_mass": float(np.sum(a["vapor"], dtype=np.float64)),
            "advection_substeps": float(nsub),
            "advection_courant": courant,
            "advection_time_fraction": fraction,
            "air_time_lag": self.cycle.lag(),
        }

    def max_stable_dt(self: Any) -> float | None:
        """Largest dt that the scalar advection takes in one sub-step: (dt / h) max_cells sum_6_faces |u| =
        advection_cfl (advection.py: a maximum principle per stage). Larger steps are stable too (they are
        sub-stepped on the device); this is the bound an adaptive dt follows so that velocity advection and
        the forces stay accurate as well. None while the air is still."""
        s = float(_face_speed_sum(self.face_u.numpy(), self.face_v.numpy(), self.face_w.numpy()).max())
        return None if s <= 0.0 else self.advection.cfl * self.cell_size / s

    def fields(self: Any) -> xr.Dataset:
        """Cell-centred snapshot with CF dims x, y, z [m]."""
        a = self._host()
        g = self.geometry
        dims = ("x", "y", "z")
        coords = {
            name: (
                name,
                g.centres(i),
                {"units": "m", "axis": name.upper(), "long_name": f"cell centre {name}"}
                # CF 4.3: a vertical coordinate not in pressure units must say which way it increases; z is
                # up (config.scene.Domain: gravity is along -z unless domain.gravity_m_s2 says otherwise)
                | ({"positive": "up"} if name == "z" else {}),
            )
            for i, name in enumerate(dims)
        }
        comps = {
            "air_velocity_x": 0.5 * (a["u"][:-1] + a["u"][1:]),
            "air_velocity_y": 0.5 * (a["v"][:, :-1] + a["v"][:, 1:]),
            "air_velocity_z": 0.5 * (a["w"][:, :, :-1] + a["w"][:, :, 1:]),
        }
        data = {
            "vapor_density": (
                dims,
                a["vapor"] / self.cell_volume,
                {
                    "units": "kg m-3",
                    "long_name": "water vapour density",
                    "standard_name": "mass_concentration_of_water_vapor_in_air",
                },
            ),
            "air_temperature": (
                dims,
                a["T"],
                {"units": "K", "long_name": "air cell temperature", "standard_name": "air_temperature"},
            ),
            "relative_humidity": (
                dims,
                self._relative_humidity(a),
                {
                    "units": "1",
                    "long_name": "relative humidity rho_v / rho_sat(T)",
                    "standard_name": "relative_humidity",
                },
            ),
            "cell_flag": (
                dims,
                a["flag"],
                {
                    "units": "1",
                    "long_name": "0 air, 1 solid, 2 liquid",
                    # CF 3.5 flags: the same codes, readable by CF tools
                    "flag_values": np.array([AIR, SOLID, LIQUID], dtype=a["flag"].dtype),
                    "flag_meanings": "air solid liquid",
                },
            ),
        }
        for name, arr in comps.items():
            data[name] = (
                dims,
                arr,
                {"units": "m s-1", "long_name": f"cell-centred {name.replace('_', ' ')}"},
            )
        return xr.Dataset(data, coords=coords)
