//! Row stores: fixed-width rows of `f64` written once, then read back in order as often as
//! needed. They are the memory the streamed evaluation ([`crate::streamed`]) does not keep.
//!
//! This crate stays free of I/O: [`MemoryRows`] keeps the rows in a `Vec` (tests, short
//! runs); the CLI supplies a store backed by a temporary file through [`RowStores`], so the
//! metrics of a replay of any length take constant memory. Values go in and come out as the
//! same bits.

use crate::EvalError;

/// Fixed-width rows of `f64`, appended, then read back in push order.
pub trait Rows {
    /// Values per row.
    fn width(&self) -> usize;
    /// Rows pushed so far.
    fn len(&self) -> usize;
    /// True when no row was pushed.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Appends one row of [`Rows::width`] values.
    fn push(&mut self, row: &[f64]) -> Result<(), EvalError>;
    /// A cursor over every row in push order. Once a cursor was taken, pushing fails.
    fn cursor(&mut self) -> Result<Box<dyn RowCursor + '_>, EvalError>;
}

/// Reads a store's rows one after another.
pub trait RowCursor {
    /// Copies the next row into `row` (of the store's width); `false` after the last.
    fn next_row(&mut self, row: &mut [f64]) -> Result<bool, EvalError>;
}

/// Makes the stores an evaluation needs.
pub trait RowStores {
    /// A new, empty store of `width` values a row.
    fn create(&mut self, width: usize) -> Result<Box<dyn Rows>, EvalError>;
}

/// Rows kept in memory.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MemoryRows {
    width: usize,
    values: Vec<f64>,
    reading: bool,
}

impl MemoryRows {
    /// An empty store of `width` values a row.
    pub fn new(width: usize) -> Self {
        MemoryRows {
            width,
            values: Vec::new(),
            reading: false,
        }
    }
}

/// Refuses a row of the wrong width, or a push after reading began.
pub fn check_push(width: usize, reading: bool, row: &[f64]) -> Result<(), EvalError> {
    if reading {
        return Err(EvalError::Store(
            "a row was pushed after the rows were read".into(),
        ));
    }
    if row.len() != width {
        return Err(EvalError::Store(format!(
            "a row of {} values pushed to a store of {width}",
            row.len()
        )));
    }
    Ok(())
}

impl Rows for MemoryRows {
    fn width(&self) -> usize {
        self.width
    }

    fn len(&self) -> usize {
        self.values.len().checked_div(self.width).unwrap_or(0)
    }

    fn push(&mut self, row: &[f64]) -> Result<(), EvalError> {
        check_push(self.width, self.reading, row)?;
        self.values.extend_from_slice(row);
        Ok(())
    }

    fn cursor(&mut self) -> Result<Box<dyn RowCursor + '_>, EvalError> {
        self.reading = true;
        Ok(Box::new(MemoryCursor {
            chunks: self.values.chunks_exact(self.width.max(1)),
        }))
    }
}

struct MemoryCursor<'a> {
    chunks: std::slice::ChunksExact<'a, f64>,
}

impl RowCursor for MemoryCursor<'_> {
    fn next_row(&mut self, row: &mut [f64]) -> Result<bool, EvalError> {
        match self.chunks.next() {
            Some(c) => {
                row.copy_from_slice(c);
                Ok(true)
            }
            None => Ok(false),
        }
    }
}

/// Makes [`MemoryRows`].
#[derive(Clone, Copy, Debug, Default)]
pub struct InMemory;

impl RowStores for InMemory {
    fn create(&mut self, width: usize) -> Result<Box<dyn Rows>, EvalError> {
        Ok(Box::new(MemoryRows::new(width)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_come_back_in_order_and_pushing_after_reading_fails() {
        let mut r = MemoryRows::new(2);
        r.push(&[1.0, -0.0]).unwrap();
        r.push(&[f64::MIN_POSITIVE, 3.5]).unwrap();
        assert!(r.push(&[1.0]).is_err());
        assert_eq!(r.len(), 2);
        let mut got = Vec::new();
        let mut row = [0.0; 2];
        {
            let mut c = r.cursor().unwrap();
            while c.next_row(&mut row).unwrap() {
                got.push(row);
            }
        }
        assert_eq!(got.len(), 2);
        assert_eq!(got[0][1].to_bits(), (-0.0f64).to_bits());
        assert_eq!(got[1], [f64::MIN_POSITIVE, 3.5]);
        assert!(r.push(&[1.0, 2.0]).is_err());
    }
}
