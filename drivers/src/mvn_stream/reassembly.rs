//! Puts fragmented messages back together. Fragments of one message share
//! type, sample counter and character; they may arrive in any order. A
//! message that never completes is given up when its slot is needed.

use super::header::{Header, MessageType};
use super::message::Datagram;

const SLOTS: usize = 8;
const STALE_SAMPLES: u32 = 4;

#[derive(Default)]
struct Slot {
    key: Option<(u32, MessageType, u32, u8)>,
    /// Arrival order, for eviction.
    age: u64,
    header: Option<Header>,
    have: u128,
    last_index: Option<u8>,
    items: u16,
    /// (fragment index, start, length) into `data`.
    parts: Vec<(u8, usize, usize)>,
    data: Vec<u8>,
}

impl Slot {
    fn reset(&mut self) {
        self.key = None;
        self.header = None;
        self.have = 0;
        self.last_index = None;
        self.items = 0;
        self.parts.clear();
        self.data.clear();
    }

    fn complete(&self) -> bool {
        match self.last_index {
            Some(l) => {
                let want = if l >= 127 {
                    u128::MAX
                } else {
                    (1u128 << (l + 1)) - 1
                };
                self.have & want == want
            }
            None => false,
        }
    }
}

/// Reassembles fragments; its buffers are reused, so steady-state
/// reassembly does not allocate.
#[derive(Default)]
pub struct Reassembler {
    slots: [Slot; SLOTS],
    clock: u64,
    out: Vec<u8>,
    given_up: u64,
    duplicate_fragments: u64,
    done: [Option<(u32, MessageType, u32, u8)>; DONE],
    done_next: usize,
}

/// What pushing a fragment gave.
pub enum Reassembled<'a> {
    /// The message is complete: header of the whole message and its payload.
    Complete(Datagram<'a>),
    /// More fragments are needed.
    Pending,
    /// This fragment of this message was already held, or its message was
    /// already completed: a repeat.
    DuplicateFragment,
    /// The fragment contradicts the others (an index past the last fragment,
    /// or a second last fragment).
    Inconsistent,
}

/// Recently completed messages remembered, so that a repeat is recognised.
const DONE: usize = 32;

impl Reassembler {
    pub fn new() -> Reassembler {
        Reassembler::default()
    }

    /// Incomplete messages given up so far (their other fragments were lost).
    pub fn given_up(&self) -> u64 {
        self.given_up
    }

    pub fn duplicate_fragments(&self) -> u64 {
        self.duplicate_fragments
    }

    /// Adds one fragment from `source` (a sender's id: fragments from two
    /// senders never mix). A whole datagram should not be pushed: it is complete.
    pub fn push(&mut self, source: u32, d: &Datagram<'_>) -> Reassembled<'_> {
        let h = d.header;
        let key = (source, h.message_type, h.sample_counter, h.character);
        self.clock += 1;
        if self.done.contains(&Some(key)) {
            self.duplicate_fragments += 1;
            return Reassembled::DuplicateFragment;
        }
        // Fragments arrive within a few samples of each other: a message of
        // the same stream this far behind will not complete.
        for s in &mut self.slots {
            if let Some((src, t, sample, c)) = s.key
                && (src, t, c) == (source, h.message_type, h.character)
                && h.sample_counter.wrapping_sub(sample) > STALE_SAMPLES
                && h.sample_counter.wrapping_sub(sample) < u32::MAX / 2
            {
                s.reset();
                self.given_up += 1;
            }
        }
        let slot = match self.slots.iter().position(|s| s.key == Some(key)) {
            Some(i) => i,
            None => {
                let i = self
                    .slots
                    .iter()
                    .position(|s| s.key.is_none())
                    .unwrap_or_else(|| {
                        let oldest = (0..SLOTS).min_by_key(|&i| self.slots[i].age).unwrap_or(0);
                        self.given_up += 1;
                        oldest
                    });
                self.slots[i].reset();
                self.slots[i].key = Some(key);
                i
            }
        };
        let s = &mut self.slots[slot];
        s.age = self.clock;
        let index = h.fragment_index();
        let bit = 1u128 << index;
        if s.have & bit != 0 {
            self.duplicate_fragments += 1;
            return Reassembled::DuplicateFragment;
        }
        let past_last = s.last_index.is_some_and(|l| index > l);
        let second_last = h.is_last_fragment() && (s.last_index.is_some() || (s.have >> index) > 1);
        if past_last || second_last {
            s.reset();
            return Reassembled::Inconsistent;
        }
        s.have |= bit;
        if h.is_last_fragment() {
            s.last_index = Some(index);
        }
        if index == 0 || s.header.is_none() {
            s.header = Some(h);
        }
        s.items = s.items.saturating_add(h.item_count);
        let start = s.data.len();
        s.data.extend_from_slice(d.payload);
        s.parts.push((index, start, d.payload.len()));
        if !s.complete() {
            return Reassembled::Pending;
        }
        s.parts.sort_unstable_by_key(|p| p.0);
        self.out.clear();
        for &(_, start, len) in &s.parts {
            self.out.extend_from_slice(&s.data[start..start + len]);
        }
        let mut header = s.header.unwrap_or(h);
        header.datagram_counter = 0x80;
        header.item_count = s.items;
        header.payload_len = self.out.len().min(usize::from(u16::MAX)) as u16;
        s.reset();
        self.done[self.done_next] = Some(key);
        self.done_next = (self.done_next + 1) % DONE;
        Reassembled::Complete(Datagram {
            header,
            payload: &self.out,
        })
    }
}
