//! Streaming input over the WebDataset shards of one split (DESIGN.md
//! section 5), with memory bounded whatever the dataset size:
//!
//! * a reader thread takes the split's shards in an order shuffled per
//!   epoch with the seed, keeps at most `open_shards` of them in memory,
//!   interleaves their samples at random into a shuffle buffer of at most
//!   `shuffle_buffer` raw (still PNG-encoded) samples and emits from it at
//!   random; with `shuffle = false` it emits the manifest order;
//! * `workers` threads decode the PNGs
//!   ([`RawSample::decode`](rdsr_formats::shard::RawSample::decode)) and
//!   reduce them to the model's resolution, so that the trainer never waits
//!   on decoding while they keep up;
//! * the consumer puts the decoded samples back into the reader's order (so
//!   the order depends on the seed alone, never on thread timing) and
//!   batches them. At most `prefetch` samples are between the reader and the
//!   consumer at any time (a credit channel enforces it).
//!
//! A corrupt shard or sample stops the stream with a
//! [`ShardError`](rdsr_formats::shard::ShardError) naming the shard and the
//! sample; with `skip_corrupt` it is skipped and counted.
//!
//! The files, each using only those before it: `split.rs` (the split of the
//! manifest and its shards: [`Split`], [`ShardInfo`], [`open_shard`]),
//! `sample.rs` (one decoded sample at the model's resolution: [`Sample`],
//! [`reduce_l8`]), `stream.rs` (the epoch stream, its reader and decoder
//! threads: [`EpochStream`], [`StreamOptions`], [`StreamStats`], [`Item`])
//! and `batch.rs` (batches on the host: [`HostBatch`], [`Batches`]).

mod batch;
mod sample;
mod split;
mod stream;

pub use batch::{Batches, HostBatch};
pub use sample::{reduce_l8, reduce_rgb8, Sample};
pub use split::{open_shard, ShardInfo, Split};
pub use stream::{shard_order, EpochStream, Item, StreamOptions, StreamStats};
