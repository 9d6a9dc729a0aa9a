"""The closed loop of one episode, written out plainly (DESIGN.md, "One step of the loop").

Per step (``dt_s``, 0.1 s by default)::

    truth = world.step(accel)                      ground truth at t
    obs   = sensing.observe(truth); hist.push(obs) what the ego perceives
    inp   = hist.window(obs, max_agents=60)        2 Hz, 3 s history of the closest agents
    pred  = predictor.predict(inp)                 every `predict_every` steps
    score = detector.score(pred, names=...)        the policy's score (all when recording)
    online.add(t, pred, ...)                       kept; all scores later, in batches
    gate  = policy.decide(...)                     nominal or fallback, and why
    plan  = (fallback if gate.fallback else nominal).plan(obs, road_map, pred, gate)
    decisions.append(t, gate)                      the episode's one decision log
    sink.step(truth, obs); recorder.log_step(...); metrics.update(truth)

This one driver serves every rollout: ``run``, sweeps, the gate calibration and ``collect``.
Two seams make that possible: a ``controller`` (any :class:`~sim.planning.planner.Planner`,
e.g. the collection's :class:`~sim.planning.speed_keeper.SpeedKeeper`) drives the ego
instead of the nominal/fallback pair, and a :class:`~sim.loop.step_view.StepSink` sees every
step's truth and observation (``collect`` cuts its scene windows there). Without a predictor
(allowed for policies that read none) nothing is predicted or scored. Every random stream
comes from the episode seed by the one rule of :mod:`sim.seeding`, so the same ``(scenario,
seed)`` gives the same traffic and the same observation noise whichever command drives it.

The detector computes only the scores the policy declares (``Policy.required_scores``;
every score when recording: the recorder plots them all); the online detection scores the
kept predictions with the full set in batched passes (:mod:`sim.metrics.online_detection`),
the same values as scoring every step.

When recording, the ego status passed to the recorder carries the ego's minimum TTC at the
step (:func:`sim.metrics.step_ttc.min_ttc_now`, ground truth), which the recorder plots and turns
into "TTC breach" events below 1.5 s.

Metrics are computed on ground truth; predictors, detector, gate and planners see only
the observed snapshot. A predictor exception or non-finite output is a *fault*: logged,
no prediction that step, the policy falls back (``"fault"``), the run goes on. Stage
timings (``world``, ``history`` = sensing + history, ``predict``, ``detect`` = scores,
relevance and the online detection's batched scoring, ``plan``, ``record`` = recorder +
metrics) are accumulated per episode, in seconds; ``reset`` (the world's start-up and
warm-up) is kept apart, so the stages are the per-step cost.

Modules: :mod:`~sim.loop.closed_loop` (:class:`~sim.loop.closed_loop.ClosedLoop`, the stepper,
and :func:`~sim.loop.closed_loop.run_episode`), :mod:`~sim.loop.config` (``LoopConfig``),
:mod:`~sim.loop.step_view` (``StepView``, ``StepSink``: what a step shows its drivers),
:mod:`~sim.loop.prediction_stage` (predicting and scoring at a step),
:mod:`~sim.loop.policy_setup` (the policy object and the scores it needs) and
:mod:`~sim.loop.result` (``EpisodeResult``, the end of an episode and its metrics). This
package imports none of them: ``import sim.loop`` loads nothing heavy.
"""
