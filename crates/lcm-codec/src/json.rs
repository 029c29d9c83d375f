//! JSON views of messages, used by `stair log dump` and the interop tests.
//! Conventions: integers and floats are numbers (NaN and infinities, which
//! JSON cannot hold, become `null` and read back as NaN), byte arrays are
//! base64 strings, nested structs are objects keyed by `.lcm` field names.

use crate::JsonError;
use base64::Engine;
use serde_json::Value;

fn describe(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("boolean {b}"),
        Value::Number(n) => format!("number {n}"),
        Value::String(_) => "a string".into(),
        Value::Array(a) => format!("an array of {}", a.len()),
        Value::Object(_) => "an object".into(),
    }
}

fn err(path: &str, expected: &str, v: &Value) -> JsonError {
    JsonError {
        path: path.to_string(),
        expected: expected.to_string(),
        found: describe(v),
    }
}

pub fn bytes_to_json(bytes: &[u8]) -> Value {
    Value::String(base64::engine::general_purpose::STANDARD.encode(bytes))
}

pub fn float_to_json(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

pub fn field<'v>(obj: &'v Value, path: &str, name: &str) -> Result<&'v Value, JsonError> {
    match obj {
        Value::Object(map) => map.get(name).ok_or_else(|| JsonError {
            path: format!("{path}.{name}"),
            expected: "a field".into(),
            found: "nothing".into(),
        }),
        other => Err(err(path, "an object", other)),
    }
}

pub fn array<'v>(v: &'v Value, path: &str) -> Result<&'v [Value], JsonError> {
    v.as_array()
        .map(Vec::as_slice)
        .ok_or_else(|| err(path, "an array", v))
}

/// A JSON array whose length must be exactly `n` (fixed-size arrays).
pub fn array_of<'v>(v: &'v Value, path: &str, n: usize) -> Result<&'v [Value], JsonError> {
    let a = array(v, path)?;
    if a.len() != n {
        return Err(err(path, &format!("an array of {n}"), v));
    }
    Ok(a)
}

pub fn bytes_from_json(v: &Value, path: &str) -> Result<Vec<u8>, JsonError> {
    let s = v.as_str().ok_or_else(|| err(path, "a base64 string", v))?;
    base64::engine::general_purpose::STANDARD
        .decode(s)
        .map_err(|_| err(path, "valid base64", v))
}

macro_rules! int_from_json {
    ($name:ident, $ty:ty) => {
        pub fn $name(v: &Value, path: &str) -> Result<$ty, JsonError> {
            v.as_i64()
                .and_then(|x| <$ty>::try_from(x).ok())
                .ok_or_else(|| err(path, stringify!($ty), v))
        }
    };
}
int_from_json!(i8_from_json, i8);
int_from_json!(u8_from_json, u8);
int_from_json!(i16_from_json, i16);
int_from_json!(i32_from_json, i32);
int_from_json!(i64_from_json, i64);

pub fn f64_from_json(v: &Value, path: &str) -> Result<f64, JsonError> {
    match v {
        Value::Null => Ok(f64::NAN),
        _ => v.as_f64().ok_or_else(|| err(path, "a number", v)),
    }
}

pub fn f32_from_json(v: &Value, path: &str) -> Result<f32, JsonError> {
    Ok(f64_from_json(v, path)? as f32)
}

pub fn bool_from_json(v: &Value, path: &str) -> Result<bool, JsonError> {
    v.as_bool().ok_or_else(|| err(path, "a boolean", v))
}

pub fn string_from_json(v: &Value, path: &str) -> Result<String, JsonError> {
    v.as_str()
        .map(str::to_string)
        .ok_or_else(|| err(path, "a string", v))
}

/// A fixed-size byte array given as base64.
pub fn fixed_bytes_from_json<const N: usize>(v: &Value, path: &str) -> Result<[u8; N], JsonError> {
    let bytes = bytes_from_json(v, path)?;
    <[u8; N]>::try_from(bytes.as_slice()).map_err(|_| JsonError {
        path: path.to_string(),
        expected: format!("{N} bytes of base64"),
        found: format!("{} bytes", bytes.len()),
    })
}
