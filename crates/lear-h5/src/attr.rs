//! Attributes: strings (variable-length UTF-8, as h5py writes `str`) and `i64`, on the root
//! (`/`), a group or a dataset (M3ED's root `version`, `raw_bag_name`, `creation_date`:
//! data-formats.md §1.2).

use hdf5::types::{TypeDescriptor, VarLenAscii, VarLenUnicode};

use crate::error::{H5Error, Result};
use crate::file::H5File;

impl H5File {
    /// The location (group or dataset) at `object` for attribute access.
    fn location(&self, object: &str) -> Result<hdf5::Location> {
        if self.is_dataset(object) {
            Ok((**self.dataset(object)?).clone())
        } else {
            Ok((*self.group(object)?).clone())
        }
    }

    fn attr_object(object: &str, name: &str) -> String {
        format!("{}@{name}", object.trim_end_matches('/'))
    }

    /// Deletes attribute `name` of `loc` if it exists, so that a set replaces it (HDF5 refuses
    /// to create an attribute twice).
    fn remove_attr_if_present(&self, loc: &hdf5::Location, what: &str, name: &str) -> Result<()> {
        if loc
            .attr_names()
            .map_err(self.op_err(what, "list attributes"))?
            .iter()
            .any(|n| n == name)
        {
            loc.delete_attr(name)
                .map_err(self.op_err(what, "replace the attribute"))?;
        }
        Ok(())
    }

    /// Sets (replacing) a string attribute.
    pub fn set_attr_str(&self, object: &str, name: &str, value: &str) -> Result<()> {
        let loc = self.location(object)?;
        let what = Self::attr_object(object, name);
        let v: VarLenUnicode =
            value
                .parse()
                .map_err(|e: hdf5::types::StringError| H5Error::Invalid {
                    path: self.path.clone(),
                    object: what.clone(),
                    what: "string",
                    detail: e.to_string(),
                })?;
        self.remove_attr_if_present(&loc, &what, name)?;
        let attr = loc
            .new_attr::<VarLenUnicode>()
            .create(name)
            .map_err(self.op_err(&what, "create the attribute"))?;
        attr.write_scalar(&v)
            .map_err(self.op_err(&what, "write the attribute"))
    }

    /// Sets (replacing) an `i64` attribute.
    pub fn set_attr_i64(&self, object: &str, name: &str, value: i64) -> Result<()> {
        let loc = self.location(object)?;
        let what = Self::attr_object(object, name);
        self.remove_attr_if_present(&loc, &what, name)?;
        let attr = loc
            .new_attr::<i64>()
            .create(name)
            .map_err(self.op_err(&what, "create the attribute"))?;
        attr.write_scalar(&value)
            .map_err(self.op_err(&what, "write the attribute"))
    }

    /// The attribute names of an object, sorted.
    pub fn attr_names(&self, object: &str) -> Result<Vec<String>> {
        let mut names = self
            .location(object)?
            .attr_names()
            .map_err(self.op_err(object, "list attributes"))?;
        names.sort();
        Ok(names)
    }

    fn attr(&self, object: &str, name: &str) -> Result<hdf5::Attribute> {
        let what = Self::attr_object(object, name);
        let loc = self.location(object)?;
        if !loc
            .attr_names()
            .map_err(self.op_err(&what, "list attributes"))?
            .iter()
            .any(|n| n == name)
        {
            return Err(self.missing(&what));
        }
        loc.attr(name)
            .map_err(self.op_err(&what, "open the attribute"))
    }

    /// Reads a string attribute (variable-length ASCII or UTF-8).
    pub fn attr_str(&self, object: &str, name: &str) -> Result<String> {
        let what = Self::attr_object(object, name);
        let attr = self.attr(object, name)?;
        let td = attr
            .dtype()
            .and_then(|d| d.to_descriptor())
            .map_err(self.op_err(&what, "read its datatype"))?;
        match td {
            TypeDescriptor::VarLenUnicode => attr
                .read_scalar::<VarLenUnicode>()
                .map(|s| s.as_str().to_owned())
                .map_err(self.op_err(&what, "read the attribute")),
            TypeDescriptor::VarLenAscii => attr
                .read_scalar::<VarLenAscii>()
                .map(|s| s.as_str().to_owned())
                .map_err(self.op_err(&what, "read the attribute")),
            other => Err(H5Error::DType {
                path: self.path.clone(),
                object: what,
                found: format!("{other}"),
                expected: "a variable-length string".into(),
            }),
        }
    }

    /// Reads an integer attribute as `i64`.
    pub fn attr_i64(&self, object: &str, name: &str) -> Result<i64> {
        let what = Self::attr_object(object, name);
        self.attr(object, name)?
            .read_scalar::<i64>()
            .map_err(self.op_err(&what, "read the attribute"))
    }
}
