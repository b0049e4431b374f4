"""The baseline controllers the proposed one is compared with: PID and PD + DOb per joint
(``controllers``), tuned to the proposed controller's feedback bandwidth on the nominal model
(``tuning``; the tuning family and its evaluation by exact polynomial arithmetic: ``family``)."""
