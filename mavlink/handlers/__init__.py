"""What the MAVLink endpoint does with each family of inbound messages, one file a family:
commands, inputs (heartbeat, sticks, offboard), missions and logs, parameters, signing.

Each is a mixin of `mavlink.endpoint.MavlinkEndpoint` (it uses the endpoint's links, bus,
counters and `_send`); the protocols themselves are pure state machines in
`mavlink/protocols/`."""
