"""The elastic body: its particle discretisation and sub-stepping (:mod:`.elastic`) and the beam
and plate theory it is checked against (:mod:`.beam`)."""
