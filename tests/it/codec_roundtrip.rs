//! Property tests of the wire codecs (CANopen, SLCAN, serial bridge) and the calibration.
//!
//! Cases per property: env `PROPTEST_CASES`, default 2000.

use precess::wire::calibration::{Calibration, Channel, ChannelCalibration, DacEncoding};
use precess::wire::canopen::{
    self, CanFrame, CanOpenMessage, Feedback, FeedbackCodes, NmtCommand, NmtState, NodeId, SdoData,
    SdoDownload, SdoRequest, SdoResponse,
};
use precess::wire::serial_frame::{
    self, AckStatus, LinkState, NackReason, SerialFrame, SerialFrameDecoder, SerialFrameError,
    SerialMessage,
};
use precess::wire::slcan::{
    SlcanBitrate, SlcanCommand, SlcanCommandParser, SlcanEvent, SlcanParser, SlcanReply,
};
use proptest::prelude::*;

fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    ProptestConfig {
        cases,
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------- strategies

fn node() -> impl Strategy<Value = NodeId> {
    (1u8..=127).prop_map(|n| NodeId::new(n).unwrap())
}

fn can_frame() -> impl Strategy<Value = CanFrame> {
    (0u16..=0x7FF, prop::collection::vec(any::<u8>(), 0..=8))
        .prop_map(|(id, d)| CanFrame::new(id, &d).unwrap())
}

fn sdo_data() -> impl Strategy<Value = SdoData> {
    prop::collection::vec(any::<u8>(), 1..=4).prop_map(|b| SdoData::from_slice(&b).unwrap())
}

fn nmt_command() -> impl Strategy<Value = NmtCommand> {
    prop_oneof![
        Just(NmtCommand::Start),
        Just(NmtCommand::Stop),
        Just(NmtCommand::EnterPreOperational),
        Just(NmtCommand::ResetNode),
        Just(NmtCommand::ResetCommunication),
    ]
}

fn nmt_state() -> impl Strategy<Value = NmtState> {
    prop_oneof![
        Just(NmtState::BootUp),
        Just(NmtState::Stopped),
        Just(NmtState::Operational),
        Just(NmtState::PreOperational),
    ]
}

fn feedback_codes() -> impl Strategy<Value = FeedbackCodes> {
    (any::<u16>(), any::<i16>(), any::<i16>()).prop_map(|(t, p, w)| FeedbackCodes {
        theta_code: t,
        phi_code: p,
        w_a_code: w,
    })
}

fn canopen_message() -> impl Strategy<Value = CanOpenMessage> {
    prop_oneof![
        (nmt_command(), prop::option::of(node()))
            .prop_map(|(command, target)| CanOpenMessage::Nmt { command, target }),
        prop::option::of(any::<u8>()).prop_map(|counter| CanOpenMessage::Sync { counter }),
        (node(), nmt_state()).prop_map(|(node, state)| CanOpenMessage::Heartbeat { node, state }),
        (node(), any::<[i16; 3]>()).prop_map(|(node, codes)| CanOpenMessage::Rpdo2 { node, codes }),
        (node(), any::<u16>(), any::<u8>(), sdo_data()).prop_map(
            |(node, index, subindex, data)| {
                CanOpenMessage::SdoRequest {
                    node,
                    request: SdoRequest::Download(SdoDownload {
                        node,
                        index,
                        subindex,
                        data,
                    }),
                }
            }
        ),
        (
            node(),
            any::<u8>().prop_filter("not an expedited download", |c| c & 0xF3 != 0x23),
            any::<u16>(),
            any::<u8>(),
            any::<[u8; 4]>()
        )
            .prop_map(|(node, command, index, subindex, data)| {
                CanOpenMessage::SdoRequest {
                    node,
                    request: SdoRequest::Other {
                        command,
                        index,
                        subindex,
                        data,
                    },
                }
            }),
        (node(), any::<u16>(), any::<u8>()).prop_map(|(node, index, subindex)| {
            CanOpenMessage::SdoResponse {
                node,
                response: SdoResponse::DownloadAck { index, subindex },
            }
        }),
        (node(), any::<u16>(), any::<u8>(), any::<u32>()).prop_map(
            |(node, index, subindex, code)| CanOpenMessage::SdoResponse {
                node,
                response: SdoResponse::Abort {
                    index,
                    subindex,
                    code,
                },
            }
        ),
        (node(), feedback_codes())
            .prop_map(|(node, codes)| CanOpenMessage::Tpdo1Feedback { node, codes }),
        (node(), any::<[i16; 3]>())
            .prop_map(|(node, codes)| CanOpenMessage::Tpdo2Readback { node, codes }),
        (node(), any::<u16>(), any::<u8>(), any::<[u8; 5]>()).prop_map(
            |(node, code, register, data)| CanOpenMessage::Emcy {
                node,
                emcy: precess::wire::canopen::Emcy {
                    code,
                    register,
                    data,
                },
            }
        ),
    ]
}

fn bitrate() -> impl Strategy<Value = SlcanBitrate> {
    (0u8..=8).prop_map(|c| SlcanBitrate::from_code(c).unwrap())
}

fn slcan_command() -> impl Strategy<Value = SlcanCommand> {
    prop_oneof![
        bitrate().prop_map(SlcanCommand::SetBitrate),
        Just(SlcanCommand::Open),
        Just(SlcanCommand::ListenOnly),
        Just(SlcanCommand::Close),
        can_frame().prop_map(SlcanCommand::Transmit),
        Just(SlcanCommand::Status),
        Just(SlcanCommand::Version),
        Just(SlcanCommand::SerialNumber),
        any::<bool>().prop_map(SlcanCommand::Timestamps),
    ]
}

fn slcan_reply() -> impl Strategy<Value = SlcanReply> {
    prop_oneof![
        Just(SlcanReply::Ack),
        Just(SlcanReply::Bell),
        Just(SlcanReply::TransmitAck),
        Just(SlcanReply::TransmitAckExtended),
        (can_frame(), prop::option::of(any::<u16>())).prop_map(|(frame, timestamp_ms)| {
            SlcanReply::Frame {
                frame,
                timestamp_ms,
            }
        }),
        any::<u8>().prop_map(SlcanReply::Status),
        (any::<u8>(), any::<u8>())
            .prop_map(|(hardware, software)| SlcanReply::Version { hardware, software }),
        any::<u16>().prop_map(SlcanReply::SerialNumber),
    ]
}

fn serial_message() -> impl Strategy<Value = SerialMessage> {
    prop_oneof![
        any::<[u16; 3]>().prop_map(|words| SerialMessage::Set { words }),
        (
            any::<u16>(),
            prop_oneof![
                Just(AckStatus::Applied),
                Just(AckStatus::AppliedClamped),
                Just(AckStatus::SafeState)
            ]
        )
            .prop_map(|(acked_seq, status)| SerialMessage::Ack { acked_seq, status }),
        prop_oneof![Just(LinkState::Safe), Just(LinkState::Active)]
            .prop_map(|state| SerialMessage::Heartbeat { state }),
        feedback_codes().prop_map(SerialMessage::Feedback),
        (
            any::<u16>(),
            prop_oneof![
                Just(NackReason::BadPayload),
                Just(NackReason::UnknownType),
                Just(NackReason::Busy),
                Just(NackReason::WatchdogTripped)
            ]
        )
            .prop_map(|(nacked_seq, reason)| SerialMessage::Nack { nacked_seq, reason }),
        Just(SerialMessage::Zero),
    ]
}

fn serial_frame() -> impl Strategy<Value = SerialFrame> {
    (any::<u16>(), serial_message()).prop_map(|(seq, message)| SerialFrame { seq, message })
}

fn channel_calibration() -> impl Strategy<Value = ChannelCalibration> {
    (
        prop_oneof![0.1f64..1000.0, -1000.0f64..-0.1],
        -100.0f64..100.0,
        -10.0f64..5.0,
        0.1f64..20.0,
        1u8..=16,
        prop_oneof![
            Just(DacEncoding::TwosComplement),
            Just(DacEncoding::OffsetBinary)
        ],
    )
        .prop_map(
            |(gain, offset, min, span, bits, encoding)| ChannelCalibration {
                amp_gain_v_per_v: gain,
                amp_offset_v: offset,
                dac_min_v: min,
                dac_max_v: min + span,
                dac_bits: bits,
                encoding,
            },
        )
}

fn slcan_events(bytes: &[u8]) -> Vec<SlcanEvent> {
    let mut p = SlcanParser::new();
    p.push(bytes);
    p.by_ref().collect()
}

/// Everything a serial decoder yields for `bytes`, including after idle flushes.
fn serial_all(bytes: &[u8]) -> Vec<Result<SerialFrame, SerialFrameError>> {
    let mut d = SerialFrameDecoder::new();
    d.push(bytes);
    let mut out: Vec<_> = d.by_ref().collect();
    while let Some(e) = d.on_idle() {
        out.push(Err(e));
        out.extend(d.by_ref());
    }
    assert!(d.buffered() < serial_frame::MAX_FRAME_LEN);
    out
}

/// Splits `bytes` at the given fractions into chunks.
fn chunks<'a>(bytes: &'a [u8], cuts: &[prop::sample::Index]) -> Vec<&'a [u8]> {
    let mut idx: Vec<usize> = cuts.iter().map(|c| c.index(bytes.len() + 1)).collect();
    idx.sort_unstable();
    let mut out = Vec::new();
    let mut prev = 0;
    for i in idx {
        out.push(&bytes[prev..i]);
        prev = i;
    }
    out.push(&bytes[prev..]);
    out
}

// ---------------------------------------------------------------- known vectors

#[test]
fn crc16_ccitt_false_check_value() {
    assert_eq!(serial_frame::crc16(b"123456789"), 0x29B1);
}

#[test]
fn serial_zero_frame_known_bytes() {
    let f = SerialFrame {
        seq: 0x0201,
        message: SerialMessage::Zero,
    };
    let body = [0x01, 0x06, 0x01, 0x02, 0x00];
    let crc = serial_frame::crc16(&body).to_le_bytes();
    assert_eq!(
        f.encode().as_bytes(),
        &[0xA5, 0x01, 0x06, 0x01, 0x02, 0x00, crc[0], crc[1]]
    );
}

// ---------------------------------------------------------------- properties

proptest! {
    #![proptest_config(config())]

    #[test]
    fn canopen_message_round_trips(m in canopen_message()) {
        prop_assert_eq!(canopen::decode(&m.encode()), Ok(m));
    }

    #[test]
    fn canopen_any_frame_decodes_without_panic(f in can_frame()) {
        if let Ok(m) = canopen::decode(&f) {
            let again = m.encode();
            prop_assert_eq!((again.id(), again.len()), (f.id(), f.len()));
            prop_assert_eq!(canopen::decode(&again), Ok(m));
        }
    }

    #[test]
    fn sdo_download_ack_matches_only_its_object(
        n in node(), index in any::<u16>(), sub in any::<u8>(), data in sdo_data(),
        other_sub in any::<u8>(),
    ) {
        let req = SdoDownload { node: n, index, subindex: sub, data };
        let ack = SdoResponse::DownloadAck { index, subindex: sub }.encode(n);
        prop_assert_eq!(req.check_response(&ack), Ok(()));
        let other = SdoResponse::DownloadAck { index, subindex: other_sub }.encode(n);
        prop_assert_eq!(req.check_response(&other).is_ok(), other_sub == sub);
    }

    #[test]
    fn feedback_quantisation_error_within_half_lsb(
        theta in -20.0f64..20.0, phi in -std::f64::consts::FRAC_PI_2..std::f64::consts::FRAC_PI_2, w in -0.3f64..0.3,
    ) {
        let q = FeedbackCodes::quantise(&Feedback { theta_rad: theta, phi_rad: phi, w_a_m: w })
            .unwrap();
        prop_assert!(!q.saturated);
        let back = q.codes.to_feedback();
        let tau = std::f64::consts::TAU;
        let d = (back.theta_rad - theta).rem_euclid(tau);
        let d = d.min(tau - d);
        prop_assert!(d <= canopen::THETA_RAD_PER_LSB / 2.0 + 1e-12);
        prop_assert!((0.0..tau).contains(&back.theta_rad));
        prop_assert!((back.phi_rad - phi).abs() <= canopen::PHI_RAD_PER_LSB / 2.0 + 1e-12);
        prop_assert!((back.w_a_m - w).abs() <= canopen::W_A_M_PER_LSB / 2.0 + 1e-12);
        prop_assert_eq!(FeedbackCodes::from_bytes(q.codes.to_bytes()), q.codes);
    }

    #[test]
    fn slcan_command_round_trips(c in slcan_command()) {
        let mut p = SlcanCommandParser::new();
        p.push(c.encode().as_bytes());
        prop_assert_eq!(p.next_command(), Some(Ok(c)));
        prop_assert_eq!(p.next_command(), None);
    }

    #[test]
    fn slcan_reply_round_trips(r in slcan_reply()) {
        prop_assert_eq!(slcan_events(r.encode().as_bytes()), vec![SlcanEvent::Reply(r)]);
    }

    #[test]
    fn slcan_soup_never_panics_and_chunking_is_irrelevant(
        soup in prop::collection::vec(any::<u8>(), 0..400),
        cuts in prop::collection::vec(any::<prop::sample::Index>(), 0..8),
    ) {
        let whole = slcan_events(&soup);
        let mut p = SlcanParser::new();
        let mut chunked = Vec::new();
        for c in chunks(&soup, &cuts) {
            p.push(c);
            chunked.extend(p.by_ref());
        }
        prop_assert_eq!(&whole, &chunked);
        let mut bytewise = Vec::new();
        let mut p = SlcanParser::new();
        for b in &soup {
            p.push(std::slice::from_ref(b));
            bytewise.extend(p.by_ref());
        }
        prop_assert_eq!(&whole, &bytewise);
        let mut c = SlcanCommandParser::new();
        c.push(&soup);
        for _ in c.by_ref() {}
    }

    #[test]
    fn slcan_valid_line_after_garbage_is_recovered(
        soup in prop::collection::vec(any::<u8>(), 0..200),
        replies in prop::collection::vec(slcan_reply(), 1..5),
        cmd in slcan_command(),
    ) {
        let mut bytes = soup.clone();
        bytes.push(b'\r');
        for r in &replies {
            bytes.extend_from_slice(r.encode().as_bytes());
        }
        let ev = slcan_events(&bytes);
        let want: Vec<_> = replies.iter().map(|r| SlcanEvent::Reply(*r)).collect();
        prop_assert!(ev.len() >= want.len());
        prop_assert_eq!(&ev[ev.len() - want.len()..], &want[..]);

        let mut bytes = soup;
        bytes.push(b'\r');
        bytes.extend_from_slice(cmd.encode().as_bytes());
        let mut p = SlcanCommandParser::new();
        p.push(&bytes);
        let all: Vec<_> = p.collect();
        prop_assert_eq!(all.last(), Some(&Ok(cmd)));
    }

    #[test]
    fn serial_frame_round_trips(f in serial_frame()) {
        let e = f.encode();
        prop_assert_eq!(serial_frame::decode_frame(e.as_bytes()), Ok((f, e.as_bytes().len())));
        let mut buf = [0u8; serial_frame::MAX_FRAME_LEN];
        let n = f.encode_into(&mut buf).unwrap();
        prop_assert_eq!(&buf[..n], e.as_bytes());
        prop_assert_eq!(serial_all(e.as_bytes()), vec![Ok(f)]);
    }

    #[test]
    fn serial_every_single_bit_flip_is_detected(f in serial_frame()) {
        let e = f.encode();
        let bytes = e.as_bytes();
        for bit in 0..bytes.len() * 8 {
            let mut b = bytes.to_vec();
            b[bit / 8] ^= 1 << (bit % 8);
            prop_assert!(serial_frame::decode_frame(&b).is_err(), "bit {} accepted", bit);
            let out = serial_all(&b);
            prop_assert!(out.iter().all(Result::is_err), "bit {}: {:?}", bit, out);
            // Flips in the seq, payload or CRC fields are CRC failures specifically.
            if bit / 8 >= 3 && bit / 8 != 5 {
                let crc_err = matches!(
                    serial_frame::decode_frame(&b),
                    Err(SerialFrameError::BadCrc { .. })
                );
                prop_assert!(crc_err, "bit {}", bit);
            }
        }
    }

    #[test]
    fn serial_soup_never_panics_and_bytewise_equals_whole(
        soup in prop::collection::vec(any::<u8>(), 0..600),
        cuts in prop::collection::vec(any::<prop::sample::Index>(), 0..8),
    ) {
        let mut whole = SerialFrameDecoder::new();
        whole.push(&soup);
        let a: Vec<_> = whole.by_ref().collect();
        prop_assert!(whole.buffered() < serial_frame::MAX_FRAME_LEN);
        let mut bytewise = SerialFrameDecoder::new();
        let mut b = Vec::new();
        for byte in &soup {
            bytewise.push(std::slice::from_ref(byte));
            b.extend(bytewise.by_ref());
        }
        prop_assert_eq!(&a, &b);
        prop_assert_eq!(whole.stats(), bytewise.stats());
        let mut chunked = SerialFrameDecoder::new();
        let mut c = Vec::new();
        for part in chunks(&soup, &cuts) {
            chunked.push(part);
            c.extend(chunked.by_ref());
        }
        prop_assert_eq!(&a, &c);
    }

    #[test]
    fn serial_soup_biased_to_sof_never_panics(
        soup in prop::collection::vec(prop_oneof![Just(0xA5u8), Just(0x01u8), 0u8..=8, any::<u8>()], 0..600),
    ) {
        let _ = serial_all(&soup);
    }

    #[test]
    fn serial_valid_frame_after_garbage_is_recovered(
        soup in prop::collection::vec(any::<u8>(), 0..300),
        frames in prop::collection::vec(serial_frame(), 1..4),
    ) {
        let mut bytes = soup;
        for f in &frames {
            bytes.extend_from_slice(f.encode().as_bytes());
        }
        let got: Vec<SerialFrame> = serial_all(&bytes).into_iter().flatten().collect();
        prop_assert!(got.len() >= frames.len());
        prop_assert_eq!(&got[got.len() - frames.len()..], &frames[..]);
    }

    #[test]
    fn calibration_properties(
        c in channel_calibration(),
        hv in prop::collection::vec(-5000.0f64..5000.0, 2..20),
    ) {
        let cal = Calibration::new([c; 3]).unwrap();
        let ch = Channel::C2;
        let step = cal.quantisation_step_hv_volts(ch);
        let (lo_code, hi_code) = c.code_range();
        let (hv_lo, hv_hi) = cal.saturation_hv_range(ch);
        let tol = 1e-9 * (1.0 + step);
        let mut hv = hv;
        hv.sort_by(f64::total_cmp);
        let mut prev: Option<(f64, i32)> = None;
        for v in hv {
            let r = cal.volts_to_code(ch, v);
            prop_assert!(cal.code_in_range(ch, r.code));
            prop_assert!((lo_code..=hi_code).contains(&r.code));
            prop_assert!(!r.non_finite);
            prop_assert!((cal.code_to_volts(ch, r.code) - r.quantised_hv_volts).abs() <= tol);
            prop_assert!(hv_lo - tol <= r.quantised_hv_volts && r.quantised_hv_volts <= hv_hi + tol);
            if r.saturated {
                prop_assert!(v < hv_lo + step / 2.0 + tol || v > hv_hi - step / 2.0 - tol);
            } else {
                prop_assert!(
                    (r.quantised_hv_volts - v).abs() <= step / 2.0 + tol,
                    "|{} - {}| > {}/2", r.quantised_hv_volts, v, step
                );
            }
            if let Some((pq, pc)) = prev {
                prop_assert!(r.quantised_hv_volts >= pq - tol, "quantised HV not monotone");
                if c.amp_gain_v_per_v > 0.0 {
                    prop_assert!(r.code >= pc);
                } else {
                    prop_assert!(r.code <= pc);
                }
            }
            prev = Some((r.quantised_hv_volts, r.code));
        }
        let z = cal.zero_code(ch);
        prop_assert!(cal.code_in_range(ch, z));
        prop_assert_eq!(c.word_to_code(c.code_to_word(z)), z);
        let rep = cal.report();
        prop_assert_eq!(rep.channels[1].zero_code, z);
    }
}
