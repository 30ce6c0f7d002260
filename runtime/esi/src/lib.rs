//! EtherCAT Slave Information files (ETG.2000, the XML a vendor ships with a device): the
//! vendor, and per device its identity, name, SyncManagers, PDOs (fixed or configurable, which
//! SyncManager assigns them by default, their entries), mailbox protocols with the CoE details,
//! and distributed-clock operation modes. Only what a master configures from is read; the rest
//! of the schema is ignored, and a malformed file is refused with the element, the line and
//! what was expected.
#![warn(missing_docs)]

use roxmltree::Node;
use thiserror::Error;

/// Why an ESI file could not be read.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum EsiError {
    /// Not well-formed XML.
    #[error("{file}: not well-formed XML: {message}")]
    Xml {
        /// The file.
        file: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A required element or attribute is missing or malformed.
    #[error("{file}:{line}: <{element}>: {what}")]
    Invalid {
        /// The file.
        file: String,
        /// Line of the element.
        line: u32,
        /// The element.
        element: String,
        /// What is wrong, and what was expected.
        what: String,
    },
}

/// One PDO entry.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PdoEntry {
    /// Object index (0 for a gap).
    pub index: u16,
    /// Subindex.
    pub sub: u8,
    /// Bit length.
    pub bits: u8,
    /// Name, as the file gives it.
    pub name: String,
}

/// One PDO.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pdo {
    /// Mapping object (0x16xx, 0x1Axx).
    pub index: u16,
    /// Name.
    pub name: String,
    /// Its entries cannot be changed.
    pub fixed: bool,
    /// It must be assigned.
    pub mandatory: bool,
    /// The SyncManager that assigns it by default (none: not assigned by default).
    pub sm: Option<u8>,
    /// Entries, in order.
    pub entries: Vec<PdoEntry>,
}

/// What the device's CoE offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Coe {
    /// SDO information service.
    pub sdo_info: bool,
    /// PDO assignment writable.
    pub pdo_assign: bool,
    /// PDO mapping writable.
    pub pdo_config: bool,
    /// SDO complete access.
    pub complete_access: bool,
}

/// A distributed-clock operation mode.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DcMode {
    /// Name (e.g. "DC").
    pub name: String,
    /// Description.
    pub description: String,
    /// Value for the DC activation register 0x0980 (0x0300: SYNC0 on).
    pub assign_activate: u16,
}

/// One device of the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Device {
    /// `<Type>` text: the order code.
    pub type_name: String,
    /// `<Name>`.
    pub name: String,
    /// Product code.
    pub product: u32,
    /// Revision.
    pub revision: u32,
    /// RxPDOs.
    pub rx: Vec<Pdo>,
    /// TxPDOs.
    pub tx: Vec<Pdo>,
    /// Mailbox protocols offered ("CoE", "FoE", "EoE", "SoE", "VoE"); empty without a mailbox.
    pub protocols: Vec<String>,
    /// CoE details, when it has CoE.
    pub coe: Option<Coe>,
    /// DC operation modes.
    pub dc: Vec<DcMode>,
}

impl Device {
    /// The PDOs of one direction assigned by default (those with a SyncManager).
    pub fn default_pdos(pdos: &[Pdo]) -> impl Iterator<Item = &Pdo> {
        pdos.iter().filter(|p| p.sm.is_some())
    }

    /// Whether it can run with SYNC0 (a DC mode that activates it).
    pub fn has_sync0(&self) -> bool {
        self.dc.iter().any(|m| m.assign_activate & 0x0300 == 0x0300)
    }
}

/// A whole file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EsiFile {
    /// Vendor ID.
    pub vendor: u32,
    /// Vendor name.
    pub vendor_name: String,
    /// The devices.
    pub devices: Vec<Device>,
}

impl EsiFile {
    /// The device whose type name, name or product code (`#x...`, `0x...` or decimal) is `key`.
    pub fn device(&self, key: &str) -> Option<&Device> {
        let code = number(key);
        self.devices.iter().find(|d| d.type_name == key || d.name == key || code == Some(d.product as u64))
    }
}

/// An ESI number: `#x1A00` (hex) or decimal; `0x` also taken.
///
/// ```
/// assert_eq!(esi::number("#x1A00"), Some(0x1A00));
/// assert_eq!(esi::number("16"), Some(16));
/// assert_eq!(esi::number("#xZZ"), None);
/// ```
pub fn number(s: &str) -> Option<u64> {
    let s = s.trim();
    match s.strip_prefix("#x").or_else(|| s.strip_prefix("0x")).or_else(|| s.strip_prefix("#X")) {
        Some(h) => u64::from_str_radix(h, 16).ok(),
        None => s.parse().ok(),
    }
}

/// Reads the ESI text of `file` (the name is for messages).
pub fn parse(text: &str, file: &str) -> Result<EsiFile, EsiError> {
    let doc =
        roxmltree::Document::parse(text).map_err(|e| EsiError::Xml { file: file.into(), message: e.to_string() })?;
    let p = Parser { file, doc: &doc };
    let root = doc.root_element();
    if root.tag_name().name() != "EtherCATInfo" {
        return Err(p.invalid(root, "the root element must be <EtherCATInfo> (ETG.2000)".into()));
    }
    let vendor = p.child(root, "Vendor")?;
    let descriptions = p.child(root, "Descriptions")?;
    let devices = p.child(descriptions, "Devices")?;
    let mut out = Vec::new();
    for d in devices.children().filter(|n| n.has_tag_name("Device")) {
        out.push(p.device(d)?);
    }
    if out.is_empty() {
        return Err(p.invalid(devices, "no <Device> in it".into()));
    }
    Ok(EsiFile {
        vendor: p.num(p.child(vendor, "Id")?, u32::MAX as u64)? as u32,
        vendor_name: vendor.children().find(|n| n.has_tag_name("Name")).and_then(|n| n.text()).unwrap_or("").into(),
        devices: out,
    })
}

/// Reads the ESI file at `path`.
pub fn load(path: &std::path::Path) -> Result<EsiFile, EsiError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| EsiError::Invalid {
        file: file.clone(),
        line: 0,
        element: "file".into(),
        what: e.to_string(),
    })?;
    parse(&text, &file)
}

struct Parser<'a, 'input> {
    file: &'a str,
    doc: &'a roxmltree::Document<'input>,
}

impl<'input> Parser<'_, 'input> {
    fn invalid(&self, n: Node, what: String) -> EsiError {
        EsiError::Invalid {
            file: self.file.into(),
            line: self.doc.text_pos_at(n.range().start).row,
            element: n.tag_name().name().into(),
            what,
        }
    }

    fn child<'a>(&self, n: Node<'a, 'input>, name: &str) -> Result<Node<'a, 'input>, EsiError> {
        n.children().find(|c| c.has_tag_name(name)).ok_or_else(|| self.invalid(n, format!("no <{name}> in it")))
    }

    fn text<'a>(&self, n: Node<'a, 'input>) -> Result<&'a str, EsiError> {
        n.text()
            .map(str::trim)
            .filter(|t| !t.is_empty())
            .ok_or_else(|| self.invalid(n, "empty: expected a value".into()))
    }

    /// The element's number, at most `max`.
    fn num(&self, n: Node, max: u64) -> Result<u64, EsiError> {
        let t = self.text(n)?;
        number(t)
            .filter(|v| *v <= max)
            .ok_or_else(|| self.invalid(n, format!("{t:?}: expected a number (#x hex or decimal) up to {max:#x}")))
    }

    fn attr_num(&self, n: Node, name: &str, max: u64) -> Result<Option<u64>, EsiError> {
        match n.attribute(name) {
            None => Ok(None),
            Some(t) => number(t).filter(|v| *v <= max).map(Some).ok_or_else(|| {
                self.invalid(n, format!("attribute {name}={t:?}: expected a number (#x hex or decimal) up to {max:#x}"))
            }),
        }
    }

    fn flag(n: Node, name: &str) -> bool {
        matches!(n.attribute(name), Some("1" | "true"))
    }

    fn device(&self, d: Node) -> Result<Device, EsiError> {
        let ty = self.child(d, "Type")?;
        let product = self.attr_num(ty, "ProductCode", u32::MAX as u64)?;
        let product = product.ok_or_else(|| self.invalid(ty, "no ProductCode attribute".into()))? as u32;
        let revision = self.attr_num(ty, "RevisionNo", u32::MAX as u64)?.unwrap_or(0) as u32;
        let name = d.children().find(|n| n.has_tag_name("Name")).and_then(|n| n.text()).unwrap_or("").trim().into();
        let mut rx = Vec::new();
        let mut tx = Vec::new();
        for c in d.children() {
            match c.tag_name().name() {
                "RxPdo" => rx.push(self.pdo(c)?),
                "TxPdo" => tx.push(self.pdo(c)?),
                _ => {}
            }
        }
        let mut protocols = Vec::new();
        let mut coe = None;
        if let Some(m) = d.children().find(|n| n.has_tag_name("Mailbox")) {
            for c in m.children().filter(|c| c.is_element()) {
                let name = c.tag_name().name();
                if ["CoE", "FoE", "EoE", "SoE", "VoE"].contains(&name) {
                    protocols.push(name.to_string());
                }
                if name == "CoE" {
                    coe = Some(Coe {
                        sdo_info: Self::flag(c, "SdoInfo"),
                        pdo_assign: Self::flag(c, "PdoAssign"),
                        pdo_config: Self::flag(c, "PdoConfig"),
                        complete_access: Self::flag(c, "CompleteAccess"),
                    });
                }
            }
        }
        let mut dc = Vec::new();
        if let Some(n) = d.children().find(|n| n.has_tag_name("Dc")) {
            for m in n.children().filter(|c| c.has_tag_name("OpMode")) {
                let field = |tag: &str| m.children().find(|c| c.has_tag_name(tag)).and_then(|c| c.text()).unwrap_or("");
                let aa = m.children().find(|c| c.has_tag_name("AssignActivate"));
                dc.push(DcMode {
                    name: field("Name").trim().into(),
                    description: field("Desc").trim().into(),
                    assign_activate: match aa {
                        Some(a) => self.num(a, u16::MAX as u64)? as u16,
                        None => 0,
                    },
                });
            }
        }
        Ok(Device { type_name: self.text(ty)?.into(), name, product, revision, rx, tx, protocols, coe, dc })
    }

    fn pdo(&self, p: Node) -> Result<Pdo, EsiError> {
        let index = self.num(self.child(p, "Index")?, u16::MAX as u64)? as u16;
        let mut entries = Vec::new();
        for e in p.children().filter(|c| c.has_tag_name("Entry")) {
            let ix = self.num(self.child(e, "Index")?, u16::MAX as u64)? as u16;
            let sub = match e.children().find(|c| c.has_tag_name("SubIndex")) {
                Some(s) => self.num(s, u8::MAX as u64)? as u8,
                None => 0,
            };
            let bits = self.num(self.child(e, "BitLen")?, 32)? as u8;
            let name = e.children().find(|c| c.has_tag_name("Name")).and_then(|c| c.text()).unwrap_or("").trim().into();
            entries.push(PdoEntry { index: ix, sub, bits, name });
        }
        Ok(Pdo {
            index,
            name: p.children().find(|c| c.has_tag_name("Name")).and_then(|c| c.text()).unwrap_or("").trim().into(),
            fixed: Self::flag(p, "Fixed"),
            mandatory: Self::flag(p, "Mandatory"),
            sm: self.attr_num(p, "Sm", 15)?.map(|v| v as u8),
            entries,
        })
    }
}
