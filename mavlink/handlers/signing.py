"""MAVLink 2 signing: SETUP_SIGNING from a ground station, the key applied to every link's
encoder, and the key file kept up to date."""
from __future__ import annotations

from flightstack.topics import ArmingState, VehicleStatus
from mavlink.protocols.signing import (SigningState, key_file_path, load_key, load_key_file, store_key_file,
                                       timestamp_from_unix)


class SigningHandlers:
    """Mixed into MavlinkEndpoint."""

    def _on_setup_signing(self, ln, m, addr, now_us):
        """PX4 (as the MAVLink spec): on any link (or only the one named), refused while
        armed; with a key active only a correctly signed one gets here at all."""
        if (self.setup_signing_link is not None and ln.name != self.setup_signing_link) \
                or m.target_system != self.sysid:
            self.counters["rx_not_for_us"] += 1
            return
        st = self.ctx.latest(VehicleStatus)
        if st is not None and st.arming_state == ArmingState.ARMED:
            self._status("SETUP_SIGNING refused: vehicle is armed", 4)
            return
        key = bytes(m.secret_key)
        self.signing.set_key(key, int(m.initial_timestamp))
        self._apply_signing()
        if not self._store_key():
            self._status("MAVLink signing key could not be stored", 3)
        self._status("MAVLink signing " + ("enabled" if self.signing.enabled else "disabled"), 5)

    def _init_signing(self, signing_key, clock) -> None:
        """A key file (PX4's 40-byte record, hex, or a passphrase) is also where SETUP_SIGNING
        stores a new key; a file that does not exist yet means "no key provisioned"."""
        self._key_path = key_file_path(signing_key)
        self.signing = SigningState()
        if signing_key is not None:
            key, ts = load_key_file(signing_key) if self._key_path else (load_key(signing_key), 0)
            if key is not None:
                self.signing.set_key(key, max(ts, timestamp_from_unix(clock())))
                self._apply_signing()

    def _store_key(self) -> bool:
        return not self._key_path or store_key_file(self._key_path, self.signing.key, self.signing.timestamp)

    def _apply_signing(self) -> None:
        for ln in self.links.values():
            s = ln.encoder.signing
            s.secret_key = self.signing.key
            s.sign_outgoing = self.signing.enabled
            s.timestamp = max(s.timestamp, self.signing.timestamp)
