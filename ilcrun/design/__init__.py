"""Design tools: pure functions that size the learning filters before an experiment.

* BSN-filtered SCILC / CITE-ILC (Lee, Wang & Chien 2008, sections 5 and 7.1):
  :func:`convergence_rate` (eq. 32), :func:`convergence_bandwidth` (eq. 33-34),
  :func:`bsn_cutoff`, :func:`bsn_design`, :func:`select_half_width` (section 7.1.4).
* Q-filter convergence conditions (Feng et al. 2017):
  :func:`qfilter_condition` (eq. 5, LTI Q) and :func:`ltv_condition` (eq. 27, LTV Q).
* Plant models and identification: :func:`plant_model` (a rig profile's model),
  :func:`load_model` / :func:`save_model` (model YAML), :func:`identify` (one recorded
  excitation run, ARX and output-error fit), :func:`fit_arx`.
* The commands ``ilcrun design bsn`` / ``design q-filter`` / ``identify`` as functions:
  :func:`design_bsn`, :func:`design_q_filter`, :func:`identify_rig` (the JSON they give, the
  summary they print, the files they write).
* Norm-optimal ILC (Amann, Owens & Rogers 1996): :func:`norm_optimal_design` (the lifted
  rate ``||L||`` by Lanczos on the law's O(N) update, the long-trial robustness margins
  against a multiplicative model error) and :func:`design_norm_optimal` (``ilcrun design
  norm-optimal``), in :mod:`ilcrun.design.norm_optimal`.
* Plots live in :mod:`ilcrun.design.plots` (matplotlib is imported only there, lazily).
"""

from ilcrun.design.bsn import (LEE2008_PLANT, BsnDesign, bsn_cutoff, bsn_design, convergence_bandwidth,
                               convergence_rate, select_half_width)
from ilcrun.design.qfilter import (FENG2017_FEEDBACK, FENG2017_FS_HZ, FENG2017_PLANT, LtvCondition,
                                   QFilterCondition, ltv_condition, qfilter_condition, zero_phase_butter_response)
from ilcrun.design.identify import IdentifyResult, fit_arx, identify, refine_oe
from ilcrun.design.model import PlantModel, load_model, nominal_model, plant_model, save_model
from ilcrun.design.norm_optimal import NormOptimalDesign, design_norm_optimal, norm_optimal_design
from ilcrun.design.report import DesignReport, design_bsn, design_model, design_q_filter, identify_rig

__all__ = [
    "PlantModel",
    "plant_model",
    "nominal_model",
    "load_model",
    "save_model",
    "IdentifyResult",
    "identify",
    "fit_arx",
    "refine_oe",
    "LEE2008_PLANT",
    "BsnDesign",
    "bsn_cutoff",
    "bsn_design",
    "convergence_bandwidth",
    "convergence_rate",
    "select_half_width",
    "FENG2017_PLANT",
    "FENG2017_FEEDBACK",
    "FENG2017_FS_HZ",
    "QFilterCondition",
    "LtvCondition",
    "qfilter_condition",
    "ltv_condition",
    "zero_phase_butter_response",
    "DesignReport",
    "design_model",
    "design_bsn",
    "design_q_filter",
    "identify_rig",
    "NormOptimalDesign",
    "norm_optimal_design",
    "design_norm_optimal",
]
