"""Reproduction of the paper's experiments (Alam & Carlucho 2024), one small module per figure/table.

- :mod:`experiments.fig2_training`: training with the LOS-PD expert (Fig. 2, returns / losses).
- :mod:`experiments.fig3_4_calm_paths`: every named path in calm water, RL beside PD (Figs. 3-4).
- :mod:`experiments.table3_wind`: the six wind cases of Table 3 / Fig. 5, RL beside PD.
- :mod:`experiments.fig6_ablation`: the no-expert ablation (Fig. 6, ``pd_episodes = 0``).
- :mod:`experiments.fig7_rl_vs_pd`: RL vs the PD baseline on three paths (Fig. 7).
- :mod:`experiments.random_goals`: fresh random destinations of the training task, RL beside PD.
- :mod:`experiments.reproduce`: all of the above, ``results.json`` and ``report.md``
  (``maritime-jax reproduce --out DIR [--quick]``).

Beside them: :mod:`experiments.learners` (DDPG/TD3/SAC table from sweeps), :mod:`experiments.disturbances`
and :mod:`experiments.disturbance_training` (randomised wind and current); shared pieces:
:mod:`experiments.common` (the run context), :mod:`experiments.published` (the paper's numbers and the
preset deviations), :mod:`experiments.stats`, :mod:`experiments.tables`, :mod:`experiments.figures`.

Every figure/table module has ``run(ctx) -> dict``, ``report(result) -> str`` (a markdown section) and ``main()``
(``python -m experiments.<module> --out DIR [--quick] [--run TRAINED_RUN]``). The expert-seeded
training is done once per :class:`~experiments.common.Context` and shared by the evaluations.
"""
