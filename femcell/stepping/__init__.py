"""Time stepping: the step engine (:mod:`.engine`) and its pieces (error, control, events,
ledger, front band, checkpoint, summary); what it tells its observers (:mod:`.observers`)."""
