//! Reading OpenCV FileStorage YAML (`%YAML:1.0`) documents with errors that name the file and
//! the key: the calibration file and the settings file share this reader.

use crate::error::{CoreError, Result};
use opencv::core::{FileNode, FileStorage, FileStorage_Mode, Mat};
use opencv::prelude::*;
use std::path::Path;

/// OR of FileStorage mode flags.
pub fn mode(flags: &[FileStorage_Mode]) -> i32 {
    flags.iter().fold(0, |acc, f| acc | *f as i32)
}

/// A FileStorage document being read; `path` names it in errors.
pub struct Reader<'a> {
    /// The open document.
    pub fs: FileStorage,
    /// The file, for messages.
    pub path: &'a Path,
}

impl<'a> Reader<'a> {
    /// The node at `key`, None when absent.
    pub fn node(&self, key: &str) -> Result<Option<FileNode>> {
        // OpenCV's own message (an assertion in persistence.cpp) would not name the file.
        let opencv = |e: opencv::Error| self.bad(key, format!("unreadable: {}", e.message));
        let node = self.fs.get(key).map_err(opencv)?;
        Ok(
            if node.empty().map_err(opencv)? || node.is_none().map_err(opencv)? {
                None
            } else {
                Some(node)
            },
        )
    }

    /// Whether `key` is present.
    pub fn has(&self, key: &str) -> Result<bool> {
        Ok(self.node(key)?.is_some())
    }

    /// The node at `key`, or the missing-key error.
    pub fn required(&self, key: &str) -> Result<FileNode> {
        self.node(key)?.ok_or_else(|| CoreError::MissingKey {
            path: self.path.to_path_buf(),
            key: key.to_string(),
        })
    }

    /// A bad-value error naming `key`.
    pub fn bad(&self, key: &str, message: impl Into<String>) -> CoreError {
        CoreError::BadValue {
            path: self.path.to_path_buf(),
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// A finite number.
    pub fn real(&self, key: &str) -> Result<f64> {
        let node = self.required(key)?;
        if !(node.is_real()? || node.is_int()?) {
            return Err(self.bad(key, "expected a number"));
        }
        let v = node.to_f64()?;
        if !v.is_finite() {
            return Err(self.bad(key, "not finite"));
        }
        Ok(v)
    }

    /// A positive integer.
    pub fn size(&self, key: &str) -> Result<usize> {
        let node = self.required(key)?;
        if !node.is_int()? {
            return Err(self.bad(key, "expected an integer"));
        }
        let v = node.to_i32()?;
        usize::try_from(v)
            .ok()
            .filter(|v| *v > 0)
            .ok_or_else(|| self.bad(key, format!("expected a positive size, got {v}")))
    }

    /// A string.
    pub fn text(&self, key: &str) -> Result<String> {
        let node = self.required(key)?;
        if !node.is_string()? {
            return Err(self.bad(key, "expected a string"));
        }
        Ok(node.to_string()?)
    }

    /// An opencv-matrix of `rows` x `cols` finite values, row-major.
    pub fn matrix(&self, key: &str, rows: usize, cols: usize) -> Result<Vec<f64>> {
        let node = self.required(key)?;
        // The header's size is checked before OpenCV reads the matrix: the error then says
        // which size the file has, and a damaged header's size never reaches OpenCV. The
        // product only: a 5x1 distortion vector is as good as a 1x5 one.
        if node.is_map()? {
            let dim = |name: &str| -> Result<Option<i32>> {
                let d = node.get(name)?;
                Ok(if d.is_int()? { Some(d.to_i32()?) } else { None })
            };
            let (r, c) = (dim("rows")?, dim("cols")?);
            let total = r.zip(c).map(|(r, c)| i64::from(r) * i64::from(c));
            if total != Some((rows * cols) as i64) {
                let shown = |d: Option<i32>| d.map_or("?".to_string(), |v| v.to_string());
                return Err(self.bad(
                    key,
                    format!(
                        "expected {rows}x{cols} values, the matrix header says {}x{}",
                        shown(r),
                        shown(c)
                    ),
                ));
            }
        }
        let mat = node
            .mat()
            .map_err(|_| self.bad(key, "expected an opencv-matrix"))?;
        if mat.total() != rows * cols {
            return Err(self.bad(
                key,
                format!(
                    "expected {rows}x{cols} values, found {}x{}",
                    mat.rows(),
                    mat.cols()
                ),
            ));
        }
        let mut as_f64 = Mat::default();
        mat.convert_to_def(&mut as_f64, opencv::core::CV_64F)?;
        let values = as_f64.reshape(1, 1)?.data_typed::<f64>()?.to_vec();
        if values.iter().any(|v| !v.is_finite()) {
            return Err(self.bad(key, "contains a non-finite value"));
        }
        Ok(values)
    }

    /// An integer.
    pub fn int(&self, key: &str) -> Result<i64> {
        let node = self.required(key)?;
        if !node.is_int()? {
            return Err(self.bad(key, "expected an integer"));
        }
        Ok(i64::from(node.to_i32()?))
    }

    /// A boolean written as 0 or 1 (FileStorage has no boolean type) or as true / false.
    pub fn flag(&self, key: &str) -> Result<bool> {
        let node = self.required(key)?;
        if node.is_int()? {
            return match node.to_i32()? {
                0 => Ok(false),
                1 => Ok(true),
                v => Err(self.bad(key, format!("expected 0 or 1, got {v}"))),
            };
        }
        if node.is_string()? {
            return match node.to_string()?.as_str() {
                "true" => Ok(true),
                "false" => Ok(false),
                v => Err(self.bad(key, format!("expected true or false, got {v:?}"))),
            };
        }
        Err(self.bad(key, "expected 0, 1, true or false"))
    }

    /// Open the text of a FileStorage YAML document; `path` names it in errors.
    pub fn open(text: &str, path: &'a Path) -> Result<Reader<'a>> {
        let fs = FileStorage::new(
            text,
            mode(&[
                FileStorage_Mode::READ,
                FileStorage_Mode::MEMORY,
                FileStorage_Mode::FORMAT_YAML,
            ]),
            "",
        )
        .map_err(|e| CoreError::Parse {
            path: path.to_path_buf(),
            line: 0,
            message: format!("not an OpenCV FileStorage YAML file: {}", e.message),
        })?;
        if !fs.is_opened()? {
            return Err(CoreError::Parse {
                path: path.to_path_buf(),
                line: 0,
                message: "not an OpenCV FileStorage YAML file".into(),
            });
        }
        // Keys are looked up in the top-level map; a document that is a list or a scalar has
        // none (and OpenCV asserts on the lookup).
        let root = fs.root(0)?;
        if !(root.is_map()? || root.empty()? || root.is_none()?) {
            return Err(CoreError::Parse {
                path: path.to_path_buf(),
                line: 0,
                message: "the document is not a map of `key: value` lines".into(),
            });
        }
        Ok(Reader { fs, path })
    }
}
