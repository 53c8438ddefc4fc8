//! Arrow columns to and from flat row-major values: a one-value feature is
//! a plain column, a wider one a fixed-size list (what LeRobot's writer
//! makes of `datasets.Sequence(length=N)`). Reading also takes variable
//! lists and other numeric types, as other writers produce them.

use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{
    Float32Type, Float64Type, Int8Type, Int16Type, Int32Type, Int64Type, UInt8Type, UInt16Type,
    UInt32Type, UInt64Type,
};
use arrow_array::{Array, ArrayRef, FixedSizeListArray, Float32Array, Int64Array};
use arrow_schema::{DataType, Field};

use crate::features::{Dtype, Feature};

/// The arrow type of `feature`'s column.
pub fn data_type(feature: &Feature) -> DataType {
    let item = match feature.dtype {
        Dtype::Float32 => DataType::Float32,
        Dtype::Int64 => DataType::Int64,
    };
    if feature.width == 1 {
        item
    } else {
        DataType::FixedSizeList(
            Arc::new(Field::new("item", item, true)),
            feature.width as i32,
        )
    }
}

/// The values of one column, row-major.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// `float32` values.
    Float32(Vec<f32>),
    /// `int64` values.
    Int64(Vec<i64>),
}

impl Values {
    /// The values as f64, for the statistics.
    pub fn to_f64(&self) -> Vec<f64> {
        match self {
            Values::Float32(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Values::Int64(v) => v.iter().map(|&x| x as f64).collect(),
        }
    }
}

/// The arrow column of `values` for `feature`.
pub fn to_array(feature: &Feature, values: Values) -> ArrayRef {
    let flat: ArrayRef = match values {
        Values::Float32(v) => Arc::new(Float32Array::from(v)),
        Values::Int64(v) => Arc::new(Int64Array::from(v)),
    };
    if feature.width == 1 {
        return flat;
    }
    let DataType::FixedSizeList(item, width) = data_type(feature) else {
        return flat;
    };
    Arc::new(FixedSizeListArray::new(item, width, flat, None))
}

/// Why a column could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ColumnError {
    /// The column's type is not numeric or not a list of numbers.
    #[error("has type {0}, not numbers or lists of numbers")]
    Type(String),
    /// A row has another number of values than the feature's shape.
    #[error("row {row} has {found} values, the feature's shape says {expected}")]
    Width {
        /// The row.
        row: usize,
        /// Values the row has.
        found: usize,
        /// Values the shape says.
        expected: usize,
    },
    /// A value is null.
    #[error("has a null value (row {0})")]
    Null(usize),
}

/// The values of `array` as f64, row-major, `width` per row.
pub fn read_f64(array: &dyn Array, width: usize) -> Result<Vec<f64>, ColumnError> {
    read(array, width, &scalars)
}

/// The values of an integer column as i64 (exact, unlike f64 past 2^53:
/// stamps in ns, ticks), row-major, `width` per row.
pub fn read_i64(array: &dyn Array, width: usize) -> Result<Vec<i64>, ColumnError> {
    read(array, width, &integers)
}

/// Reads a plain (not list) column.
type PlainReader<T> = dyn Fn(&dyn Array) -> Result<Vec<T>, ColumnError>;

/// The values of `array`, row-major, `width` per row, each plain run of
/// values read by `plain`.
fn read<T>(array: &dyn Array, width: usize, plain: &PlainReader<T>) -> Result<Vec<T>, ColumnError> {
    match array.data_type() {
        DataType::FixedSizeList(..) | DataType::List(_) | DataType::LargeList(_) => {
            let mut out = Vec::with_capacity(array.len() * width);
            for row in 0..array.len() {
                if array.is_null(row) {
                    return Err(ColumnError::Null(row));
                }
                let item = list_item(array, row)?;
                if item.len() != width {
                    return Err(ColumnError::Width {
                        row,
                        found: item.len(),
                        expected: width,
                    });
                }
                out.extend(read(item.as_ref(), 1, plain)?);
            }
            Ok(out)
        }
        _ if width != 1 => Err(ColumnError::Width {
            row: 0,
            found: 1,
            expected: width,
        }),
        _ => {
            if let Some(row) = (0..array.len()).find(|&r| array.is_null(r)) {
                return Err(ColumnError::Null(row));
            }
            plain(array)
        }
    }
}

/// Row `row` of a list column.
fn list_item(array: &dyn Array, row: usize) -> Result<ArrayRef, ColumnError> {
    if let Some(a) = array.as_fixed_size_list_opt() {
        Ok(a.value(row))
    } else if let Some(a) = array.as_list_opt::<i32>() {
        Ok(a.value(row))
    } else if let Some(a) = array.as_list_opt::<i64>() {
        Ok(a.value(row))
    } else {
        Err(ColumnError::Type(array.data_type().to_string()))
    }
}

/// The values of a plain integer column as i64.
fn integers(array: &dyn Array) -> Result<Vec<i64>, ColumnError> {
    if let Some(a) = array.as_primitive_opt::<Int64Type>() {
        return Ok(a.values().to_vec());
    }
    if let Some(a) = array.as_primitive_opt::<UInt64Type>() {
        return a
            .values()
            .iter()
            .map(|&x| i64::try_from(x).map_err(|_| ColumnError::Type(format!("uint64 {x}"))))
            .collect();
    }
    if let Some(a) = array.as_primitive_opt::<Int32Type>() {
        return Ok(a.values().iter().map(|&x| i64::from(x)).collect());
    }
    if let Some(a) = array.as_primitive_opt::<UInt32Type>() {
        return Ok(a.values().iter().map(|&x| i64::from(x)).collect());
    }
    Err(ColumnError::Type(format!(
        "{} (an integer column)",
        array.data_type()
    )))
}

/// The values of a plain numeric column as f64.
fn scalars(array: &dyn Array) -> Result<Vec<f64>, ColumnError> {
    macro_rules! each {
        ($($t:ty),+) => {
            $(if let Some(a) = array.as_primitive_opt::<$t>() {
                return Ok(a.values().iter().map(|&x| x as f64).collect());
            })+
        };
    }
    each!(Float64Type, Int64Type, UInt64Type);
    macro_rules! lossless {
        ($($t:ty),+) => {
            $(if let Some(a) = array.as_primitive_opt::<$t>() {
                return Ok(a.values().iter().map(|&x| f64::from(x)).collect());
            })+
        };
    }
    lossless!(
        Float32Type,
        Int32Type,
        Int16Type,
        Int8Type,
        UInt32Type,
        UInt16Type,
        UInt8Type
    );
    if let Some(a) = array.as_boolean_opt() {
        return Ok(a
            .iter()
            .map(|b| f64::from(u8::from(b == Some(true))))
            .collect());
    }
    Err(ColumnError::Type(array.data_type().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::Source;

    fn vector(width: usize) -> Feature {
        Feature {
            key: "v",
            dtype: Dtype::Float32,
            width,
            names: None,
            source: Source::Observation,
        }
    }

    #[test]
    fn a_vector_round_trips_as_a_fixed_size_list() {
        let f = vector(3);
        let a = to_array(&f, Values::Float32(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]));
        assert_eq!(a.len(), 2);
        assert!(matches!(a.data_type(), DataType::FixedSizeList(_, 3)));
        assert_eq!(
            read_f64(a.as_ref(), 3),
            Ok(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
        );
        assert_eq!(
            read_f64(a.as_ref(), 4),
            Err(ColumnError::Width {
                row: 0,
                found: 3,
                expected: 4
            })
        );
    }

    #[test]
    fn a_scalar_is_a_plain_column_and_strings_are_refused() {
        let f = Feature {
            dtype: Dtype::Int64,
            ..vector(1)
        };
        let a = to_array(&f, Values::Int64(vec![7, 8]));
        assert_eq!(a.data_type(), &DataType::Int64);
        assert_eq!(read_f64(a.as_ref(), 1), Ok(vec![7.0, 8.0]));
        let s = arrow_array::StringArray::from(vec!["a"]);
        assert!(matches!(read_f64(&s, 1), Err(ColumnError::Type(_))));
    }
}
