"""Gaits: schedules of phases (:mod:`~biped_opt.gaits.schedule`), their OCP
(:mod:`~biped_opt.gaits.builder`), initial guesses, solves, verification and metrics."""
