//! The sample ESI files (written for these tests from the ETG.2000 schema) read as they say,
//! and malformed ones are refused with the line and element.

fn sample() -> esi::EsiFile {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/ravs-mock.xml");
    esi::load(&path).unwrap()
}

#[test]
fn devices_identities_pdos_mailbox_and_dc_are_read() {
    let f = sample();
    assert_eq!((f.vendor, f.vendor_name.as_str(), f.devices.len()), (0x0A55, "ravs mock devices", 3));
    let b = f.device("RAVS-DRIVE-B").unwrap();
    assert_eq!((b.product, b.revision, b.name.as_str()), (0x0040_2002, 0x0002_0001, "ravs mock CiA402 drive B"));
    assert_eq!(b.rx.len(), 2);
    assert_eq!((b.rx[0].index, b.rx[0].sm, b.rx[0].fixed, b.rx[0].mandatory), (0x1600, Some(2), false, true));
    assert_eq!(b.rx[1].sm, None, "0x1601 is not assigned by default");
    let e: Vec<_> = b.tx[0].entries.iter().map(|e| (e.index, e.sub, e.bits)).collect();
    assert_eq!(e, [(0x6041, 0, 16), (0x6064, 0, 32), (0x606C, 0, 32), (0x6061, 0, 8)]);
    assert_eq!(esi::Device::default_pdos(&b.rx).count(), 1);
    assert_eq!(b.protocols, ["CoE"]);
    assert_eq!(b.coe, Some(esi::Coe { sdo_info: false, pdo_assign: true, pdo_config: true, complete_access: false }));
    assert_eq!(b.dc.len(), 2);
    assert!(b.has_sync0());
    let fixed = f.device("0x402003").unwrap();
    assert!(fixed.rx[0].fixed && fixed.tx[0].fixed);
    let io = f.device("#x808").unwrap();
    assert!(io.protocols.is_empty() && io.coe.is_none() && !io.has_sync0());
    assert_eq!(io.rx[0].entries[2], esi::PdoEntry { index: 0, sub: 0, bits: 6, name: String::new() }, "a gap");
    assert!(f.device("nothing").is_none());
}

#[test]
fn malformed_files_are_refused_with_line_and_element() {
    let good = include_str!("data/ravs-mock.xml");
    let e = esi::parse("<EtherCATInfo><Vendor>", "x.xml").unwrap_err();
    assert!(matches!(&e, esi::EsiError::Xml { .. }) && e.to_string().starts_with("x.xml: not well-formed XML"), "{e}");
    let e = esi::parse("<Info/>", "x.xml").unwrap_err().to_string();
    assert_eq!(e, "x.xml:1: <Info>: the root element must be <EtherCATInfo> (ETG.2000)");
    let bad = good.replace(
        "<BitLen>32</BitLen><Name>Target position</Name><DataType>",
        "<BitLen>forty</BitLen><Name>Target position</Name><DataType>",
    );
    let e = esi::parse(&bad, "x.xml").unwrap_err().to_string();
    assert!(e.starts_with("x.xml:27: <BitLen>: \"forty\": expected a number"), "{e}");
    let bad = good.replace("ProductCode=\"#x00402002\" ", "");
    let e = esi::parse(&bad, "x.xml").unwrap_err().to_string();
    assert!(e.contains("<Type>: no ProductCode attribute"), "{e}");
    let bad = good.replace("<Entry><Index>#x0</Index><BitLen>7</BitLen></Entry>", "<Entry><BitLen>7</BitLen></Entry>");
    assert!(esi::parse(&bad, "x.xml").unwrap_err().to_string().contains("<Entry>: no <Index> in it"));
    assert!(esi::load(std::path::Path::new("/nonexistent.xml")).unwrap_err().to_string().contains("/nonexistent.xml"));
}
