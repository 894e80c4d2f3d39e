"""Prescribed wall motions: piston wave-maker paddle laws and the motion objects the step moves
wall particles with (:mod:`.paddles`)."""
