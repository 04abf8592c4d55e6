"""Commander: arming, modes, failsafes, land detector, command handling (pure state machines)."""
