//! Writing scripts one checked record at a time.

use std::io::Write;

use crate::{Record, ScriptError, Sequence, VERSION, write_line};

/// before writing it (a refused record writes nothing). For the daemon's
/// journal: flush or sync `W` as durability requires.
pub struct ScriptWriter<W> {
    writer: W,
    sequence: Sequence,
}

impl<W: Write> ScriptWriter<W> {
    /// Starts a script: writes the header line.
    pub fn new(writer: W) -> Result<Self, ScriptError> {
        let mut w = ScriptWriter {
            writer,
            sequence: Sequence::new(),
        };
        w.write(&Record::Header { version: VERSION })?;
        Ok(w)
    }

    /// Goes on with a script whose records so far left `sequence` (see
    /// [`crate::ScriptReader::into_sequence`]); `writer` appends to it. The script
    /// must end with a line ending.
    pub fn resume(writer: W, sequence: Sequence) -> Self {
        ScriptWriter { writer, sequence }
    }

    /// Checks and writes one record.
    pub fn write(&mut self, record: &Record) -> Result<(), ScriptError> {
        let line = self.sequence.line + 1;
        let mut next = self.sequence.clone();
        next.accept(line, record)?;
        write_line(&mut self.writer, record).map_err(|source| ScriptError::Stream { line, source })?;
        self.sequence = next;
        Ok(())
    }

    /// The order state after the records written so far.
    pub fn sequence(&self) -> &Sequence {
        &self.sequence
    }

    pub fn get_mut(&mut self) -> &mut W {
        &mut self.writer
    }

    /// Checks that the script may end here (see [`Sequence::finish`]) and
    /// gives the writer back, flushed.
    pub fn finish(mut self) -> Result<W, ScriptError> {
        self.sequence.finish(self.sequence.line)?;
        let line = self.sequence.line;
        self.writer
            .flush()
            .map_err(|source| ScriptError::Stream { line, source })?;
        Ok(self.writer)
    }
}

// ---------------------------------------------------------------------------
