"""Handover success P_HSR of the up-edges ``v_c -> v_c^t`` of the dependability graph ([model §5][model-graph]).

Models
------
- ``"constant"`` (the paper, default): ``P_HSR = success`` (½) for every attachment.
- ``"link"``: the handover to tower t in cell c succeeds with the probability that the target cell's
  reference signal stands clear of the sensitivity by the handover hysteresis::

      P_HSR(c, t) = p_max / (1 + exp(-(P̄_r(c, t) - sensitivity - hysteresis_db) / scale_db))

  with ``P̄_r`` the expected received power of the target ([`bvlos.model.radio.PairLinks`][bvlos.model.radio.PairLinks]
  ``power_dbm``). It is increasing in ``P̄_r``, in ``(0, p_max)``, and ``p_max/2`` when the target is
  exactly ``hysteresis_db`` above the sensitivity. ``p_max < 1`` is the failure rate of even a strong
  handover (signalling, random access).

The decoupled graph's up-edge ``v_c -> v_c^t`` does not know the serving tower (it is also the first
attachment at the start), so the hysteresis is taken relative to the sensitivity, not to the serving
tower's power as an A3 event (``target > serving + hysteresis``) would be; a coupled graph would be needed
for that.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import expit

from bvlos.config.parameters import Handover


def handover_success(
    power_dbm: ArrayLike, sensitivity_dbm: float = -100.0, handover: Handover = Handover()
) -> NDArray[np.float64]:
    """P_HSR of the up-edge into each pair.

    Parameters
    ----------
    power_dbm
        float (P,): expected received power of each pair's tower in its cell, dBm (ignored by the
        constant model, which needs only its length).
    sensitivity_dbm
        the link model's sensitivity, dBm.
    handover
        the model.

    Returns
    -------
    float64 (P,), for [`bvlos.plan.graph.build_graph`][bvlos.plan.graph.build_graph] ``handover_success``.
    """
    power = np.asarray(power_dbm, dtype=float).reshape(-1)
    if handover.model == "constant":
        return np.full(power.shape, float(handover.success))
    return handover.p_max * expit((power - sensitivity_dbm - handover.hysteresis_db) / handover.scale_db)
