"""Gradient-based tuning and identification built on jaxtrack's public API.

* :mod:`tuning.metrics`: the metrics of one rollout (peaks with soft-max surrogates, RMS values,
  the LQR cost); :mod:`tuning.objectives`: their weighted sums, robust versions over a set of
  speeds, constraint penalties.
* :mod:`tuning.fields`: which :class:`jaxtrack.VehicleParams` fields may be varied, chosen by
  name (the physical ones of :data:`jaxtrack.FIELDS`), and their bounded parametrisation.
* :mod:`tuning.optimize`: the optax loop over the gain and any physical fields (:func:`tune`);
  :mod:`tuning.result`: its :class:`TuneResult`, files and :func:`load_result`.
* :mod:`tuning.identify`: the unpublished K_g, C_g from the printed eigenvalues, and the
  weights Q, R behind the printed gain (:func:`identify_all`, :func:`identified_vehicle`).

jaxtrack never imports this package (its ``tune`` command imports it inside the command).
"""

from .fields import check_fields as check_fields
from .fields import tunable_fields as tunable_fields
from .identify import identified_vehicle as identified_vehicle
from .identify import identified_weights as identified_weights
from .identify import identify_all as identify_all
from .objectives import DEFAULT_SPEEDS as DEFAULT_SPEEDS
from .objectives import METRICS as METRICS
from .objectives import TUNING_SETTINGS as TUNING_SETTINGS
from .objectives import Objective as Objective
from .objectives import evaluate as evaluate
from .optimize import tune as tune
from .result import TuneResult as TuneResult
from .result import load_result as load_result
