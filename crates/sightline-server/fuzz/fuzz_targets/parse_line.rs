//! Fuzzes the request parser and the reply formatter: any bytes give a request or an error,
//! never a panic, and every reply is one ASCII line.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sightline_geometry::PoseFormat;
use sightline_server::protocol::{Reply, format_reply, parse_request};

fuzz_target!(|data: &[u8]| {
    let reply = match parse_request(data) {
        Ok(request) => {
            if let Some(seq) = request.seq {
                // A parsed sequence number is echoed first.
                let line = format_reply(Some(seq), request.mode, &Reply::Pong, PoseFormat::Abb);
                assert!(line.starts_with(&seq.to_string()) || line.starts_with('{'));
            }
            format_reply(request.seq, request.mode, &Reply::Help, PoseFormat::Kuka)
        }
        Err(e) => format_reply(e.seq, e.mode, &e.reply(), PoseFormat::Ros),
    };
    assert!(reply.is_ascii(), "{reply:?}");
    assert!(!reply.contains('\n') && !reply.contains('\r'), "{reply:?}");
});
