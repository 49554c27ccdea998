//! What an anonymous reader can cost the service, bounded: at most [`ReadLimits::max_streams`]
//! live streams (beyond, 503 with Retry-After); a connection whose peer stops reading is
//! closed once its writes have stalled for [`ReadLimits::stall`] ([`StallGuard`], so an
//! unread stream cannot hold its buffers); and reads that need the token when the API
//! listens beyond loopback. The counts are shared with the status.

use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};

pub use crate::service::readers::{ReadCounters, ReadLimits, ReadersStatus, STREAM_RETRY_AFTER, StreamSlot};

/// A connection whose writes fail once they have made no progress for `stall`: the
/// server then closes it and frees what it held. A timer is armed with the first write
/// that cannot proceed, so the connection is woken (and closed) even if the socket never
/// becomes writable again.
pub struct StallGuard<S> {
    inner: S,
    stall: Duration,
    since: Option<Pin<Box<tokio::time::Sleep>>>,
    counters: Arc<ReadCounters>,
}

impl<S> StallGuard<S> {
    /// Guards `inner`.
    pub fn new(inner: S, stall: Duration, counters: Arc<ReadCounters>) -> Self {
        Self { inner, stall, since: None, counters }
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for StallGuard<S> {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl<S: AsyncWrite + Unpin> StallGuard<S> {
    fn watch<T>(&mut self, cx: &mut Context<'_>, r: Poll<std::io::Result<T>>) -> Poll<std::io::Result<T>> {
        if r.is_ready() {
            self.since = None;
            return r;
        }
        let stall = self.stall;
        let timer = self.since.get_or_insert_with(|| Box::pin(tokio::time::sleep(stall)));
        if timer.as_mut().poll(cx).is_ready() {
            self.counters.stalled.fetch_add(1, Ordering::Relaxed);
            return Poll::Ready(Err(std::io::Error::new(std::io::ErrorKind::TimedOut, "the peer stopped reading")));
        }
        Poll::Pending
    }
}

use std::future::Future as _;

impl<S: AsyncWrite + Unpin> AsyncWrite for StallGuard<S> {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<std::io::Result<usize>> {
        let r = Pin::new(&mut self.inner).poll_write(cx, buf);
        self.watch(cx, r)
    }
    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[std::io::IoSlice<'_>],
    ) -> Poll<std::io::Result<usize>> {
        let r = Pin::new(&mut self.inner).poll_write_vectored(cx, bufs);
        self.watch(cx, r)
    }
    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        let r = Pin::new(&mut self.inner).poll_flush(cx);
        self.watch(cx, r)
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

/// The send buffer of each API connection \[bytes\] (the kernel doubles it).
pub const SEND_BUFFER: usize = 64 * 1024;

/// The API's listener: each accepted connection behind a [`StallGuard`].
pub struct GuardedListener {
    /// The socket.
    pub inner: tokio::net::TcpListener,
    /// The stall limit.
    pub stall: Duration,
    /// Where stalls are counted.
    pub counters: Arc<ReadCounters>,
}

impl axum::serve::Listener for GuardedListener {
    type Io = StallGuard<tokio::net::TcpStream>;
    type Addr = std::net::SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        loop {
            match self.inner.accept().await {
                Ok((s, a)) => {
                    // A small send buffer: a peer that stops reading is felt (and, stalled,
                    // closed) after a few status documents, not after megabytes.
                    let _ = socket2::SockRef::from(&s).set_send_buffer_size(SEND_BUFFER);
                    return (StallGuard::new(s, self.stall, self.counters.clone()), a);
                }
                // Out of file descriptors and the like: wait, as axum's own listener does.
                Err(_) => tokio::time::sleep(Duration::from_millis(50)).await,
            }
        }
    }

    fn local_addr(&self) -> std::io::Result<Self::Addr> {
        self.inner.local_addr()
    }
}
