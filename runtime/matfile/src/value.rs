//! The values a `.mat` file holds.

/// MATLAB array classes this reader understands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// double.
    Double,
    /// single.
    Single,
    /// int8.
    Int8,
    /// uint8.
    Uint8,
    /// int16.
    Int16,
    /// uint16.
    Uint16,
    /// int32.
    Int32,
    /// uint32.
    Uint32,
    /// int64.
    Int64,
    /// uint64.
    Uint64,
}

impl Class {
    /// The class from its code in the array flags; `None` for non-numeric classes.
    pub fn from_code(c: u8) -> Option<Self> {
        Some(match c {
            6 => Class::Double,
            7 => Class::Single,
            8 => Class::Int8,
            9 => Class::Uint8,
            10 => Class::Int16,
            11 => Class::Uint16,
            12 => Class::Int32,
            13 => Class::Uint32,
            14 => Class::Int64,
            15 => Class::Uint64,
            _ => return None,
        })
    }

    /// MATLAB's name of the class.
    pub fn name(self) -> &'static str {
        match self {
            Class::Double => "double",
            Class::Single => "single",
            Class::Int8 => "int8",
            Class::Uint8 => "uint8",
            Class::Int16 => "int16",
            Class::Uint16 => "uint16",
            Class::Int32 => "int32",
            Class::Uint32 => "uint32",
            Class::Int64 => "int64",
            Class::Uint64 => "uint64",
        }
    }
}

/// A real numeric or logical array, values widened to f64, column-major as MATLAB stores them.
#[derive(Clone, Debug, PartialEq)]
pub struct NumericArray {
    /// The class it was saved as.
    pub class: Class,
    /// Whether MATLAB marked it logical.
    pub logical: bool,
    /// Dimensions, at least two.
    pub dims: Vec<usize>,
    /// Values in column-major order.
    pub data: Vec<f64>,
}

impl NumericArray {
    /// Rows and columns of a 2-D array; `None` for more dimensions.
    pub fn shape2(&self) -> Option<(usize, usize)> {
        match self.dims.as_slice() {
            [r, c] => Some((*r, *c)),
            [r, c, rest @ ..] if rest.iter().all(|&d| d == 1) => Some((*r, *c)),
            _ => None,
        }
    }

    /// Value at row `r`, column `c` of a 2-D array.
    pub fn at(&self, r: usize, c: usize) -> f64 {
        self.data[c * self.dims[0] + r]
    }
}

/// A struct array: `fields` names, one value per element and field.
#[derive(Clone, Debug, PartialEq)]
pub struct StructArray {
    /// Dimensions.
    pub dims: Vec<usize>,
    /// Field names in file order.
    pub fields: Vec<String>,
    /// Element-major: element `i`, field `j` is at `i * fields.len() + j`.
    pub values: Vec<Value>,
}

impl StructArray {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// Whether the struct array has no element.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Field `name` of element `i`.
    pub fn field(&self, i: usize, name: &str) -> Option<&Value> {
        let j = self.fields.iter().position(|f| f == name)?;
        self.values.get(i * self.fields.len() + j)
    }
}

/// One MATLAB value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// Numeric or logical array.
    Numeric(NumericArray),
    /// Character array (as text; rows of a 2-D char array are concatenated column-major).
    Char {
        /// Dimensions.
        dims: Vec<usize>,
        /// The characters.
        text: String,
    },
    /// Cell array, column-major.
    Cell {
        /// Dimensions.
        dims: Vec<usize>,
        /// The cells, column-major.
        items: Vec<Value>,
    },
    /// Struct array.
    Struct(StructArray),
}

fn dims_text(d: &[usize]) -> String {
    d.iter().map(|v| v.to_string()).collect::<Vec<_>>().join("x")
}

impl Value {
    /// A short description such as "uint8 481x321 array" or "1x5 cell", for error messages.
    pub fn describe(&self) -> String {
        match self {
            Value::Numeric(a) => {
                format!("{}{} {} array", if a.logical { "logical " } else { "" }, a.class.name(), dims_text(&a.dims))
            }
            Value::Char { dims, .. } => format!("{} char array", dims_text(dims)),
            Value::Cell { dims, .. } => format!("{} cell", dims_text(dims)),
            Value::Struct(s) => format!("{} struct with fields {}", dims_text(&s.dims), s.fields.join(", ")),
        }
    }
}
