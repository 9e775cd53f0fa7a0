"""Inverse RL of the effort-safety weight omega from COM trajectories (thesis sections 5.7-5.9).

Estimators (sbi-like: build, ``fit`` on simulations, ``predict`` on observations):

All of them fit on a :class:`comtraj.SimulationBank` (or arrays ``X, omega``): for a template
dataset, ``SimulationBank.from_dataset(ds, level="trial")``, one mean trajectory per unit.

* :class:`irl.tm.TemplateMatcher` - IRL-TM, softmax-weighted template matching (section 5.7).
* :class:`irl.cnmp.CNMP` - conditional neural movement primitive used for data augmentation
  (section 5.8.1), and :func:`irl.cnmp.augment` for one CNMP per omega.
* :class:`irl.dann.DANN` - IRL-DANN, the MLP regressor trained on simulated + CNMP data (5.8).

Posteriors over omega (beyond the thesis; fitted on a :class:`comtraj.SimulationBank`):

* :class:`irl.posterior.OmegaPosterior` - densities on [0, 1]: mean, MAP, credible intervals.
* :class:`irl.posterior.KernelPosterior` - IRL-TM's weights as a calibrated kernel posterior.
* :class:`irl.posterior.NPE` - a binned neural posterior estimator on the IRL-DANN trunk.
* :mod:`irl.calibration` (SBC, coverage), :mod:`irl.misspecification` (is a trajectory
  producible?), :mod:`irl.recovery` (parameter-recovery study, ``scripts/recovery.py``).

Studies and reports: :mod:`irl.study` (Algorithm 5 and the TM/DANN comparison), :mod:`irl.human`
(estimates for recorded subjects), :mod:`irl.plots`, :mod:`irl.report`. Never imports mujoco or
squatsim: data come through :mod:`comtraj` (template datasets and CSV files).
"""

from irl.data import as_bank, stratified_split
from irl.tm import TemplateMatcher, TMConfig

__all__ = ["TMConfig", "TemplateMatcher", "as_bank", "stratified_split"]
