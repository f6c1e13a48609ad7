"""The air mass at one airframe: steady wind, JSBSim's Milspec turbulence and its random seed.

Writes JSBSim's ``atmosphere/*`` properties (wind ENU [m/s] in, NED [ft/s] out) through the
nodes the airframe's :class:`~uavsim.flight.jsbsim_fdm.Properties` hands it, and switches the
total-wind report of the :class:`~uavsim.flight.jsbsim_state.StateReadout` on once the air moves.
"""

from __future__ import annotations

from typing import Any, Protocol

from uavsim.core.frames import M_TO_FT
from uavsim.flight.airframe_config import AirframeError
from uavsim.flight.jsbsim_state import PropertyNode, StateReadout


class NodeSource(Protocol):
    """Where the air mass finds its property nodes (:class:`~uavsim.flight.jsbsim_fdm.Properties`)."""

    fdm: Any

    def node(self, name: str) -> PropertyNode:
        """The node of JSBSim property ``name``."""
        ...


class AirMass:
    """Wind, turbulence and JSBSim's random seed of one aircraft.

    Parameters
    ----------
    props : NodeSource
        The aircraft's property tree.
    readout : StateReadout
        Its state readout, told where JSBSim's total wind is once a wind or turbulence is set.
    type_name : str
        Airframe type (for error messages).
    """

    def __init__(self, props: NodeSource, readout: StateReadout, type_name: str) -> None:
        self._props = props
        self._readout = readout
        self.type_name = type_name
        self._set_nodes: tuple[PropertyNode, PropertyNode, PropertyNode] | None = None
        self._last: tuple[float, float, float] | None = None
        #: The seed written to ``simulation/randomseed``, None until one is.
        self.random_seed: int | None = None

    def forget_wind(self) -> None:
        """Write the next wind even if it equals the last (a re-trim reset JSBSim's)."""
        self._last = None

    def set_wind_enu(self, east_mps: float, north_mps: float, up_mps: float) -> None:
        """Set the steady wind of the air mass, ENU [m/s] (held until changed; a repeat writes nothing).

        JSBSim adds its own turbulence (:meth:`set_turbulence`) on top. After the first call the
        state readout reports JSBSim's total wind (as of the last step). JSBSim's trim ignores
        the wind, so a caller ramps it in after the trim
        (:class:`uavsim.flight.environment.WindField` does).

        Parameters
        ----------
        east_mps, north_mps, up_mps : float
            Wind velocity (where the air goes), local ENU [m/s].
        """
        w = (east_mps, north_mps, up_mps)
        if w == self._last:  # a steady wind: nothing to write
            return
        self._last = w
        nodes = self._set_nodes
        if nodes is None:
            node = self._props.node
            nodes = self._set_nodes = (
                node("atmosphere/wind-north-fps"),
                node("atmosphere/wind-east-fps"),
                node("atmosphere/wind-down-fps"),
            )
            self._enable_wind_report()
        nodes[0].set_double_value(north_mps * M_TO_FT)
        nodes[1].set_double_value(east_mps * M_TO_FT)
        nodes[2].set_double_value(-up_mps * M_TO_FT)

    def set_random_seed(self, seed: int) -> None:
        """Seed JSBSim's generator (``simulation/randomseed``), once.

        Raises
        ------
        AirframeError
            If a different seed was already set.
        """
        seed = int(seed)
        if self.random_seed is not None and self.random_seed != seed:
            raise AirframeError(f"{self.type_name}: JSBSim's random seed is already {self.random_seed}")
        self.random_seed = seed
        self._props.fdm["simulation/randomseed"] = seed

    def set_turbulence(self, jsbsim_type: int, w20_mps: float, severity: int) -> None:
        """Switch on JSBSim's Milspec turbulence (``atmosphere/turb-type`` 3 Dryden, 4 Tustin).

        Its noise comes from JSBSim's generator: seed it with :meth:`set_random_seed`.

        Parameters
        ----------
        jsbsim_type : int
            ``atmosphere/turb-type``.
        w20_mps : float
            Wind speed at 20 ft [m/s], the MIL-F-8785C low-altitude intensity.
        severity : int
            Probability-of-exceedance index 0-7 (``atmosphere/turbulence/milspec/severity``).
        """
        fdm = self._props.fdm
        fdm["atmosphere/turb-type"] = int(jsbsim_type)
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = w20_mps * M_TO_FT
        fdm["atmosphere/turbulence/milspec/severity"] = int(severity)
        self._enable_wind_report()

    def _enable_wind_report(self) -> None:
        if self._readout.wind_nodes is None:
            node = self._props.node
            self._readout.wind_nodes = (
                node("atmosphere/total-wind-north-fps"),
                node("atmosphere/total-wind-east-fps"),
                node("atmosphere/total-wind-down-fps"),
            )


__all__ = ["AirMass", "NodeSource"]
