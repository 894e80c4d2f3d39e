"""The data model every layer shares: particle state and status bits (:mod:`.state`), static
configuration (:mod:`.config`), traced parameters (:mod:`.params`), strategy objects
(:mod:`.strategy`), input validation (:mod:`.validation`), constants and the runtime set-up."""
