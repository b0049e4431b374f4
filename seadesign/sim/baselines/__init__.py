"""The baseline controllers the proposed one is compared with: PID and PD + DOb per joint
(``controllers``), tuned to the proposed controller's feedback bandwidth on the nominal model
(``tuning``)."""
