"""A CANopen master nobody here wrote (the `canopen` package over python-can's `slcan`
interface) driving `hil-sim --pty --protocol slcan` through config/precess-cia401.eds, for
tests/it/canopen_peer.rs:

    python master.py PTY EDS NODE_ID

Reads the identity, the device type and 0x6443/0x6444 by SDO through the EDS, writes the
error values and modes as a master would, reads the PDO configuration by SDO, starts the node
(NMT), writes RPDO2, waits for TPDO1 and prints one JSON object on stdout.
"""

import json
import sys
import time

import canopen

CODES = [1000, -2000, 3000]


def main() -> None:
    port, eds, node_id = sys.argv[1], sys.argv[2], int(sys.argv[3])
    net = canopen.Network()
    net.connect(interface="slcan", channel=port, bitrate=500000, sleep_after_open=0)
    out = {}
    try:
        node = net.add_node(node_id, eds)
        # The master's own heartbeat (node 127, operational), as a controller sends it.
        heartbeat = net.send_periodic(0x700 + 127, [0x05], 0.1)
        sdo = node.sdo
        ident = sdo["Identity object"]
        out["device_type"] = sdo["Device type"].raw
        out["error_register"] = sdo["Error register"].raw
        out["identity"] = {
            "vendor_id": ident["Vendor-ID"].raw,
            "product_code": ident["Product code"].raw,
            "revision_number": ident["Revision number"].raw,
            "serial_number": ident["Serial number"].raw,
        }
        out["eds_identity"] = {
            "vendor_id": node.object_dictionary[0x1018][1].default,
            "product_code": node.object_dictionary[0x1018][2].default,
        }
        mode = sdo["Analogue output error mode"]
        value = sdo["Analogue output error value integer"]
        out["error_mode_before"] = [mode[i].raw for i in (1, 2, 3)]
        # Configure the fail-safe as a master would, then read it back.
        for i in (1, 2, 3):
            value[i].raw = -5 * i
            mode[i].raw = 1
        out["error_value"] = [value[i].raw for i in (1, 2, 3)]
        out["error_mode"] = [mode[i].raw for i in (1, 2, 3)]
        # The PDO configuration, read from the module by SDO.
        node.rpdo.read()
        node.tpdo.read()
        rpdo, tpdo = node.rpdo[2], node.tpdo[1]
        out["rpdo2"] = {"cob_id": rpdo.cob_id, "map": [v.name for v in rpdo.map]}
        out["tpdo1"] = {"cob_id": tpdo.cob_id, "map": [v.name for v in tpdo.map]}

        node.nmt.state = "OPERATIONAL"
        time.sleep(0.1)
        for v, code in zip(rpdo.map, CODES):
            v.raw = code
        for _ in range(5):
            rpdo.transmit()
            time.sleep(0.05)
        out["written"] = CODES
        out["outputs"] = [sdo["Write analogue output 16-bit"][i].raw for i in (1, 2, 3)]
        tpdo.wait_for_reception(timeout=5)
        received = []
        for _ in range(3):
            tpdo.wait_for_reception(timeout=5)
            received.append([v.raw for v in tpdo.map])
        out["tpdo1_values"] = received
        try:
            sdo["Measured state"]["Theta"].raw
            out["measured_state_sdo"] = "read"
        except canopen.SdoAbortedError as e:
            out["measured_state_sdo"] = f"abort 0x{e.code:08X}"
        heartbeat.stop()
    finally:
        net.disconnect()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
