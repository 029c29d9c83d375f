/// The primitive types of the LCM type language.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Primitive {
    Int8,
    Int16,
    Int32,
    Int64,
    Byte,
    Float,
    Double,
    String,
    Boolean,
}

impl Primitive {
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "int8_t" => Self::Int8,
            "int16_t" => Self::Int16,
            "int32_t" => Self::Int32,
            "int64_t" => Self::Int64,
            "byte" => Self::Byte,
            "float" => Self::Float,
            "double" => Self::Double,
            "string" => Self::String,
            "boolean" => Self::Boolean,
            _ => return None,
        })
    }

    /// The name as written in `.lcm` files (and hashed into fingerprints).
    pub fn name(self) -> &'static str {
        match self {
            Self::Int8 => "int8_t",
            Self::Int16 => "int16_t",
            Self::Int32 => "int32_t",
            Self::Int64 => "int64_t",
            Self::Byte => "byte",
            Self::Float => "float",
            Self::Double => "double",
            Self::String => "string",
            Self::Boolean => "boolean",
        }
    }

    /// Types allowed as array length fields.
    pub fn is_integer(self) -> bool {
        matches!(self, Self::Int8 | Self::Int16 | Self::Int32 | Self::Int64)
    }

    /// Smallest encoding in bytes (a string is at least its length and NUL).
    pub fn min_wire_size(self) -> usize {
        match self {
            Self::Int8 | Self::Byte | Self::Boolean => 1,
            Self::Int16 => 2,
            Self::Int32 | Self::Float => 4,
            Self::Int64 | Self::Double => 8,
            Self::String => 5,
        }
    }
}

/// A member's element type.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum TypeRef {
    Primitive(Primitive),
    /// Fully qualified: `package.name` (or just `name` when there is no package).
    Struct(String),
}

/// One array dimension, outermost first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dim {
    /// Fixed size; `text` is the size as written (it is hashed as written).
    Const { size: usize, text: String },
    /// Sized by an earlier integer member of the same struct.
    Var { length_field: String },
}

impl Dim {
    /// The size token as lcm-gen hashes it.
    pub fn size_text(&self) -> &str {
        match self {
            Dim::Const { text, .. } => text,
            Dim::Var { length_field } => length_field,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    pub name: String,
    pub ty: TypeRef,
    pub dims: Vec<Dim>,
    /// The comment written just before the member, if any.
    pub comment: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    pub ty: Primitive,
    pub name: String,
    /// The value as written in the `.lcm` file (already checked to fit `ty`).
    pub value: String,
    pub comment: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct StructDef {
    /// Package, possibly dotted (`a.b`); empty when the file declares none.
    pub package: String,
    pub name: String,
    pub members: Vec<Member>,
    pub constants: Vec<Constant>,
    pub comment: Option<String>,
    /// Where it was defined, for error messages.
    pub source: String,
}

impl StructDef {
    /// `package.name`, the name other structs refer to and lcm-spy shows.
    pub fn full_name(&self) -> String {
        if self.package.is_empty() {
            self.name.clone()
        } else {
            format!("{}.{}", self.package, self.name)
        }
    }
}
